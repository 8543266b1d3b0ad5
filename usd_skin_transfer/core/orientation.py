"""Consistent winding: faces re-wound alike within each orientable patch.

Exports come half-flipped (panels mirrored in a DCC, faces reversed by hand). The
result is ``igl.bfs_orient``'s, found by a counting test, a compiled search or a
double cover of the face graph, whichever is cheapest, and handed to libigl only
where its visiting order decides.
"""

import igl
import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from .native import jit, topology_loops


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
