"""Garment clean-up before the solve: welding, connected pieces, distinct faces.

Pipelines send unwelded panels (Marvelous Designer's "Unweld" export), stray
points, zero-area faces and half-flipped windings. None of it may change the
points we write back, so everything here works on a *solve mesh* and keeps the
map back to the original points.
"""

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from ..settings import TOLERANCES
from .laplacian import edge_squares
from .native import jit, topology_loops


def weld_map(V, tolerance):
    """Map coincident points (closer than ``tolerance``) to one representative.

    Parameters
    ----------
    V : (n,3) float array
    tolerance : float

    Returns
    -------
    rep : (n,) int64 array
        Index into the welded point list for every original point.
    welded : (w,) int64 array
        Original index of each welded point (its representative).
    """
    n = len(V)
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    # Identical points first: a cluster of k copies (exports park unused points at the
    # origin) would hand the tree k² pairs; the copies are welded exactly instead.
    first = _first_identical(V)
    distinct = np.flatnonzero(first == np.arange(n))
    tolerance = max(tolerance, 0.0)
    near = distinct[_weld_candidates(V[distinct], tolerance)]
    pairs = np.zeros((0, 2), dtype=np.int64)
    if near.size > 1:
        # An unbalanced, uncompacted tree builds faster and finds the same pairs.
        tree = cKDTree(V[near], balanced_tree=False, compact_nodes=False)
        pairs = near[tree.query_pairs(tolerance, output_type="ndarray")].reshape(-1, 2)
    pairs = np.vstack([pairs, np.column_stack([np.arange(n), first])[first != np.arange(n)]])
    if len(pairs) == 0:
        return np.arange(n, dtype=np.int64), np.arange(n, dtype=np.int64)
    graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = csgraph.connected_components(graph, directed=False)
    _, welded, rep = np.unique(labels, return_index=True, return_inverse=True)
    return rep.astype(np.int64), welded.astype(np.int64)


def _weld_candidates(V, tolerance):
    """Points that may lie within ``tolerance`` of another one ((c,) int64, ascending).

    Two such points differ by at most ``tolerance`` along every axis, so in
    the order along an axis every gap between them is that small too: a point
    with both gaps wider has no partner. Sifting axis by axis leaves the few
    near-duplicates for the kd-tree instead of the whole garment.
    """
    candidates = np.arange(len(V), dtype=np.int64)
    for d in range(V.shape[1]):
        if candidates.size < 2:
            break
        x = V[candidates, d]
        order = np.argsort(x, kind="stable")
        close = np.diff(x[order]) <= tolerance
        near = np.zeros(candidates.size, dtype=bool)
        near[order[1:][close]] = True
        near[order[:-1][close]] = True
        candidates = candidates[near]
        if 2 * candidates.size > len(V):  # a dense garment: more sifting would cost more than the tree saves
            break
    return candidates


def _first_identical(V):
    """For every point, the lowest index of a bit-identical point ((n,) int64).

    Only rows sharing an x coordinate can be identical, so the exact row comparison
    runs on those few.
    """
    n = len(V)
    first = np.arange(n, dtype=np.int64)
    order = np.argsort(V[:, 0], kind="stable")
    equal = V[order[1:], 0] == V[order[:-1], 0]
    shared = np.zeros(n, dtype=bool)
    shared[1:] |= equal
    shared[:-1] |= equal
    candidates = np.sort(order[shared])
    if candidates.size:
        rows = np.ascontiguousarray(V[candidates]).view(np.dtype((np.void, V.dtype.itemsize * 3))).ravel()
        _, lowest, group = np.unique(rows, return_index=True, return_inverse=True)
        first[candidates] = candidates[lowest[group.ravel()]]
    return first


def solve_faces(F, rep):
    """Faces of the welded mesh, dropping faces that collapsed onto an edge or point.

    Parameters
    ----------
    F : (m,3) int array, original point indices
    rep : (n,) int array, from :func:`weld_map`

    Returns
    -------
    F_welded : (k,3) int64 array
    """
    F = np.asarray(F, dtype=np.int64)
    identity = rep.size == 0 or (rep[-1] == rep.size - 1 and np.array_equal(rep, np.arange(rep.size)))
    Fw = F if identity else rep[F]  # nothing welded: the common case, no gather
    keep = (Fw[:, 0] != Fw[:, 1]) & (Fw[:, 1] != Fw[:, 2]) & (Fw[:, 0] != Fw[:, 2])
    return Fw if keep.all() else Fw[keep]  # callers never write to it


def vertex_components(F, n):
    """Connected pieces of a triangle mesh.

    Parameters
    ----------
    F : (m,3) int array
    n : int

    Returns
    -------
    labels : (n,) int64 array
        Piece id of every vertex; vertices in no face get -1.
    count : int
        Number of pieces (ids 0..count-1).
    """
    if len(F) >= jit.THRESHOLDS.orientation_faces or (len(F) and jit.numba_loaded()):
        labels, count = jit.compiled(topology_loops.vertex_pieces)(np.ascontiguousarray(F, dtype=np.int64), n)
        return labels, int(count)
    referenced = np.zeros(n, dtype=bool)
    referenced[F.ravel()] = True
    i = np.concatenate([F[:, 0], F[:, 1]])
    j = np.concatenate([F[:, 1], F[:, 2]])
    graph = sp.coo_matrix((np.ones(i.size, dtype=np.int8), (i, j)), shape=(n, n))
    _, labels = csgraph.connected_components(graph, directed=False)
    labels, count = _dense_ranks(labels, referenced)
    return labels, count


def piece_members(labels):
    """Vertex ids of every piece, grouped in one sort, ascending within each.

    Parameters
    ----------
    labels : (n,) int array
        Dense piece ids 0..count-1 (:func:`vertex_components`), -1 for a point in no piece.

    Returns
    -------
    list of (k,) int arrays, one per piece in id order
    """
    order = np.argsort(labels, kind="stable")
    order = order[labels[order] >= 0]
    return np.split(order, np.flatnonzero(np.diff(labels[order])) + 1) if order.size else []


def _dense_ranks(labels, selected):
    """Rank of each selected label among the distinct selected labels; -1 elsewhere.

    The ``return_inverse`` of ``np.unique(labels[selected])``, from a presence
    table instead of a sort.

    Parameters
    ----------
    labels : (n,) non-negative int array
    selected : (n,) bool array

    Returns
    -------
    ranks : (n,) int64 array
    count : int
    """
    present = np.zeros(int(labels.max(initial=-1)) + 1, dtype=bool)
    present[labels[selected]] = True
    rank = np.cumsum(present) - 1
    return np.where(selected, rank[labels], -1).astype(np.int64), int(np.count_nonzero(present))


def weld(V, F, scale):
    """:func:`weld_map` at ``TOLERANCES.merge`` × ``scale``, at most ``TOLERANCES.merge_edges``
    × the median non-zero edge of ``F``.

    The cap keeps a garment made large by a piece parked far away from welding its
    fine detail together; the median is only taken when the first weld joined points.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    scale : float
        The garment's size (its bounding diagonal).

    Returns
    -------
    rep, welded
        As :func:`weld_map`.
    """
    tolerance = TOLERANCES.merge * scale
    rep, welded = weld_map(V, tolerance)
    if welded.size == len(V) or not len(F):
        return rep, welded
    squared = edge_squares(V, F).ravel()
    squared = squared[squared > 0]
    cap = TOLERANCES.merge_edges * float(np.sqrt(np.median(squared))) if squared.size else tolerance
    return weld_map(V, cap) if cap < tolerance else (rep, welded)


def bounding_diagonal(V):
    """Diagonal of the bounding box of ``V`` in its principal-axis frame.

    For a garment in bind pose this is its axis-aligned box (garments line up
    with the skeleton's axes); unlike the axis-aligned box it does not change
    when the character is rotated, so neither do D nor the weights.

    Parameters
    ----------
    V : (n,3) float array

    Returns
    -------
    diagonal : float, 0 for fewer than two distinct points
    """
    if len(V) < 2:
        return 0.0
    centred = V - V.mean(axis=0)
    _, axes = np.linalg.eigh(centred.T @ centred)
    local = centred @ axes
    return float(np.linalg.norm(local.max(axis=0) - local.min(axis=0)))


def distinct_faces(F):
    """``F`` with each set of three corners once: the first of coincident faces, whatever its winding.

    Parameters
    ----------
    F : (m,3) int array

    Returns
    -------
    (k,3) int64 array, in the order of ``F``
    """
    F = np.asarray(F, dtype=np.int64)
    if len(F) == 0:
        return F
    keys = corner_keys(F, int(F.max()) + 1)
    order = np.argsort(keys, kind="stable")
    repeat = np.zeros(len(F), dtype=bool)
    repeat[order[1:]] = keys[order[1:]] == keys[order[:-1]]
    return F[~repeat]


def corner_keys(F, n):
    """One integer per face naming its three corners, whatever their order.

    Parameters
    ----------
    F : (m,3) int array
    n : int
        Number of points.

    Returns
    -------
    (m,) int64 array: equal for faces with the same corners (comparable within one call)
    """
    corners = np.sort(np.asarray(F, dtype=np.int64), axis=1)
    if n < 2 ** 21:  # three corners in one int64 key
        return (corners[:, 0] * n + corners[:, 1]) * n + corners[:, 2]
    return np.unique(corners, axis=0, return_inverse=True)[1].ravel()
