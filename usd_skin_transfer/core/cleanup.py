"""Garment clean-up before the solve: welding, orientation, connected pieces.

Pipelines send unwelded panels (Marvelous Designer's "Unweld" export), stray
points, zero-area faces and half-flipped windings. None of it may change the
points we write back, so everything here works on a *solve mesh* and keeps the
map back to the original points.
"""

import igl
import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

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


def oriented_faces(F):
    """Faces re-wound consistently within each orientable connected patch.

    Same result as ``igl.bfs_orient``: patches are faces joined by edges with
    exactly two faces, and the lowest-numbered face of each keeps its winding.

    Parameters
    ----------
    F : (m,3) int64 array

    Returns
    -------
    F_oriented : (m,3) int64 array
    """
    F = np.ascontiguousarray(F, dtype=np.int64)
    if len(F) == 0:
        return F
    compiled = len(F) >= jit.THRESHOLDS.orientation_faces or jit.numba_loaded()
    if not compiled and _consistently_wound(F):  # the compiled search is cheaper than this test
        return F
    flip = _compiled_flips(F) if compiled else _winding_flips(F)
    if flip is not None and not flip.any():
        return F
    if flip is None:  # a case where bfs_orient's visiting order matters: let it decide
        return igl.bfs_orient(F)[0]
    oriented = F.copy()
    oriented[flip] = F[flip, ::-1]
    return oriented


def _consistently_wound(F):
    """True when no two faces run along a shared edge the same way.

    Then every edge has at most two faces, wound oppositely, so there is
    nothing to flip; most exports are like this, and the test is a counting
    sort of the half-edges instead of the patch search (25x cheaper at 1M).
    """
    tail = F.ravel()
    head = F[:, [1, 2, 0]].ravel()
    if np.any(tail == head):
        return False  # collapsed faces: bfs_orient decides
    n = int(F.max()) + 1
    counts = sp.coo_matrix((np.ones(tail.size, dtype=np.int32), (tail, head)), shape=(n, n)).tocsr()
    return bool(counts.data.max() == 1)


def _compiled_flips(F):
    """:func:`_winding_flips`'s flips from :func:`topology_loops.winding_flips`; None where it declines."""
    if np.any((F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])):
        return None  # a collapsed face: bfs_orient decides
    flip = jit.compiled(topology_loops.winding_flips)(F, int(F.max()) + 1)
    return None if flip[0] < 0 else flip.astype(bool)


def _winding_flips(F):
    """Which faces to reverse ((m,) bool array); None where parity is not defined.

    A patch is orientable when its faces split into two classes such that
    faces across each shared edge agree; the class of the first face keeps its
    winding. That is the component structure of a double cover of the face
    graph (face f as f and f', an edge joins f–n and f'–n' when both wind the
    edge oppositely, f–n' and f'–n when they wind it the same way).
    """
    m = len(F)
    tail = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    head = np.concatenate([F[:, 2], F[:, 0], F[:, 1]])
    if np.any(tail == head):
        return None
    lo, hi = np.minimum(tail, head), np.maximum(tail, head)
    key = lo * (int(F.max()) + 1) + hi
    order = np.argsort(key, kind="stable")  # radix sort: the cheapest grouping of edges
    key = key[order]
    starts = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
    degree = np.diff(np.append(starts, key.size))
    first = order[starts[degree == 2]]
    second = order[starts[degree == 2] + 1]
    f1, f2 = first % m, second % m
    same_way = (tail[first] < head[first]) == (tail[second] < head[second])
    # Two faces on the same three points (the same index sum is necessary):
    # bfs_orient flips once per shared edge there, so let it decide.
    total = F.sum(axis=1)
    suspect = total[f1] == total[f2]
    if np.any(np.all(np.sort(F[f1[suspect]], axis=1) == np.sort(F[f2[suspect]], axis=1), axis=1)):
        return None
    i = np.concatenate([f1, f1 + m])
    j = np.concatenate([np.where(same_way, f2 + m, f2), np.where(same_way, f2, f2 + m)])
    cover = sp.coo_matrix((np.ones(i.size, dtype=np.int8), (i, j)), shape=(2 * m, 2 * m))
    _, side = csgraph.connected_components(cover, directed=False)
    if np.any(side[:m] == side[m:]):
        return None  # a non-orientable patch
    # Components are numbered by their lowest node: a patch's lowest face f has
    # side[f] < side[f'], and keeps its winding.
    return side[m:] < side[:m]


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
