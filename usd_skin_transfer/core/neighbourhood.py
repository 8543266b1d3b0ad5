"""Mesh neighbourhoods for the smoothing: adjacency, edge lengths, the region.

The smoothing region is every inpainted vertex plus every vertex within
geodesic (edge-path) distance D of one, or next to one (an edge of a coarse mesh
can be longer than D). :class:`SmoothingRegions` collects it
solve by solve; on large meshes it is computed on a second thread while the
inpainting's factorisation (which releases the GIL) runs, since it needs only
the points to be inpainted, not their weights.
"""

from concurrent import futures

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from .native import geometry_loops, jit, topology_loops


def adjacency(F, n):
    """Unweighted vertex adjacency of a triangle mesh.

    Parameters
    ----------
    F : (m,3) int array
    n : int
        Number of vertices.

    Returns
    -------
    A : (n,n) scipy.sparse.csr_matrix
        1 where two vertices share an edge, symmetric, zero diagonal.
    """
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if jit.worth_it(len(F)):
        indptr, indices = jit.compiled(topology_loops.vertex_adjacency)(np.ascontiguousarray(F), n)
        return sp.csr_matrix((np.ones(indices.size), indices, indptr), shape=(n, n))
    tail, head = np.concatenate([F[:, 0], F[:, 1], F[:, 2]]), np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    lo, hi = np.minimum(tail, head), np.maximum(tail, head)
    # A radix sort of integer edge keys gives each edge once, sorted (the upper
    # triangle in canonical CSR); adding its transpose (a counting-sort
    # transpose and a linear merge) fills in the lower one without a second sort.
    edges = _sorted_unique((lo * n + hi)[lo != hi])  # collapsed faces: no self loops
    lo, hi = np.divmod(edges, n)
    indptr = np.concatenate([[0], np.cumsum(np.bincount(lo, minlength=n))])
    upper = sp.csr_matrix((np.ones(edges.size), hi.astype(np.int32), indptr), shape=(n, n))
    return (upper + upper.T).tocsr()


def _sorted_unique(keys):
    keys = np.sort(keys, kind="stable")
    return keys[np.concatenate([keys[:1] == keys[:1], keys[1:] != keys[:-1]])]


def smoothing_region(V, F, seeds, max_distance, adjacency_matrix=None):
    """Vertices within edge-path distance ``max_distance`` of any seed, and the seeds' 1-ring.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    seeds : (n,) bool array
        Inpainted vertices.
    max_distance : float
    adjacency_matrix : (n,n) scipy.sparse.csr_matrix, optional
        :func:`adjacency` of ``F``, when the caller already has it.

    Returns
    -------
    region : (n,) bool array, a superset of ``seeds``
    """
    region = seeds.copy()
    if not seeds.any() or max_distance <= 0:
        return region
    A = adjacency(F, len(V)) if adjacency_matrix is None else adjacency_matrix
    lengths = edge_lengths(V, A)
    # Zero-length edges (duplicated points) would be dropped as "no edge" by csgraph.
    graph = sp.csr_matrix((np.maximum(lengths, 1e-300), A.indices, A.indptr), shape=A.shape)
    dist = csgraph.dijkstra(graph, indices=np.flatnonzero(seeds), min_only=True, limit=max_distance)
    # A seed's own ring is on the seam, however long its edges (a coarse LOD's can exceed D).
    region |= np.isfinite(dist) | (A @ seeds.astype(np.float64) > 0)
    return region


def near_fixed(V, A, inpainted, max_distance):
    """Inpainted points within edge-path distance ``max_distance`` of a point that is not, or next to one.

    The shortest path from the fixed points to an inpainted one leaves the fixed
    set at a seam point (a fixed point next to an inpainted one) and then runs
    through inpainted points only, so the search starts at the seam and keeps to
    the inpainted part of the mesh: its cost grows with that part, not the garment.

    Parameters
    ----------
    V : (n,3) float array
    A : (n,n) scipy.sparse.csr_matrix
        :func:`adjacency` of the mesh.
    inpainted : (n,) bool array
    max_distance : float

    Returns
    -------
    (n,) bool array, within ``inpainted``
    """
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    leaving = inpainted[A.indices] & ~inpainted[rows]
    seam = np.zeros(A.shape[0], dtype=bool)
    seam[rows[leaving]] = True
    if not seam.any() or max_distance <= 0:
        return np.zeros(A.shape[0], dtype=bool)
    keep = inpainted[A.indices] & (inpainted[rows] | seam[rows])
    lengths = np.maximum(edge_lengths(V, A), 1e-300)[keep]  # zero-length edges must stay edges
    graph = sp.csr_matrix((lengths, (rows[keep], A.indices[keep])), shape=A.shape)
    dist = csgraph.dijkstra(graph, indices=np.flatnonzero(seam), min_only=True, limit=max_distance)
    # An inpainted point next to a fixed one lies on the seam, however long the edge
    # between them (a coarse LOD's edges can be longer than D).
    on_seam = np.zeros(A.shape[0], dtype=bool)
    on_seam[A.indices[leaving]] = True
    return inpainted & (np.isfinite(dist) | on_seam)


def edge_lengths(V, A):
    """Length of every stored edge of ``A``, in its CSR order.

    Parameters
    ----------
    V : (n,3) float array
    A : (n,n) scipy.sparse.csr_matrix

    Returns
    -------
    lengths : (nnz,) float64 array
    """
    # Per coordinate on contiguous columns, the row side repeated rather than
    # gathered: the sums of np.linalg.norm(V[i] - V[j], axis=1) in its order
    # (x² + y², then + z²), bit for bit, without (nnz,3) strided temporaries.
    if jit.worth_it(A.nnz):
        return jit.compiled(geometry_loops.csr_edge_lengths)(np.ascontiguousarray(V, dtype=np.float64), A.indptr,
                                                          A.indices)
    counts = np.diff(A.indptr)
    squared = np.zeros(A.indices.size)
    for d in range(3):
        x = np.ascontiguousarray(V[:, d], dtype=np.float64)
        delta = np.repeat(x, counts) - x[A.indices]
        squared += delta * delta
    return np.sqrt(squared)


class SmoothingRegions:
    """The smoothing region of a garment, accumulated over its solves.

    The region of a union of seeds is the union of their regions (a vertex is
    within D of some seed of either set), so each solve's part can be found as
    soon as its unknown points are known.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    max_distance : float
    background : bool
        Find each part on a worker thread (for large meshes; the compiled
        adjacency and edge lengths release the GIL).
    """

    def __init__(self, V, F, max_distance, background):
        self.V, self.F, self.max_distance = V, F, max_distance
        self._pool = futures.ThreadPoolExecutor(max_workers=1) if background else None
        self._adjacency = None
        self._parts = []

    def adjacency(self):
        """:func:`adjacency` of the mesh, built once."""
        if self._adjacency is None:
            self._adjacency = adjacency(self.F, len(self.V))
        return self._adjacency

    def add(self, seeds):
        """Add the points one solve inpaints ((n,) bool array, not modified afterwards)."""
        if self._pool is None:
            self._parts.append(seeds)
        else:
            self._parts.append(self._pool.submit(self._region, seeds))

    def _region(self, seeds):
        return smoothing_region(self.V, self.F, seeds, self.max_distance, adjacency_matrix=self.adjacency())

    def result(self):
        """``(A, region)``: the (n,n) csr adjacency and the (n,) bool region of every seed added."""
        if self._pool is None:
            seeds = np.logical_or.reduce(self._parts) if self._parts else np.zeros(len(self.V), dtype=bool)
            region = self._region(seeds)
        else:
            parts = [part.result() for part in self._parts]
            self._pool.shutdown()
            region = np.logical_or.reduce(parts) if parts else np.zeros(len(self.V), dtype=bool)
        return self.adjacency(), region
