"""Smoothing of the inpainted region and its neighbourhood (step 3 of the paper).

The region is every inpainted vertex plus every vertex within geodesic
(edge-path) distance D of one; the sweeps are in-place Gauss-Seidel in vertex
order, ``w_i ← (1 − s)·w_i + s·mean(w_j, j ∈ 1-ring)``, compiled with numba.
Only the rows touched (region and its 1-ring) and the joints non-zero there
are gathered into a dense block, so the cost does not grow with J.
"""

import logging

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph

log = logging.getLogger(__name__)

try:
    import numba
except ImportError:  # pragma: no cover - numba is a declared dependency
    numba = None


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
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    A = sp.coo_matrix((np.ones(i.size), (i, j)), shape=(n, n)).tocsr()
    A = A + A.T
    A.setdiag(0)
    A.eliminate_zeros()
    A.data[:] = 1.0
    return A


def smoothing_region(V, F, seeds, max_distance):
    """Vertices within edge-path distance ``max_distance`` of any seed.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    seeds : (n,) bool array
        Inpainted vertices.
    max_distance : float

    Returns
    -------
    region : (n,) bool array, a superset of ``seeds``
    """
    region = seeds.copy()
    if not seeds.any() or max_distance <= 0:
        return region
    A = adjacency(F, len(V)).tocoo()
    lengths = np.linalg.norm(V[A.row] - V[A.col], axis=1)
    # Zero-length edges (duplicated points) would be dropped as "no edge" by csgraph.
    graph = sp.csr_matrix((np.maximum(lengths, 1e-300), (A.row, A.col)), shape=A.shape)
    dist = csgraph.dijkstra(graph, indices=np.flatnonzero(seeds), min_only=True, limit=max_distance)
    region |= np.isfinite(dist)
    return region


def gauss_seidel_python(W, order, indptr, indices, steps, strength):
    """Plain-Python Gauss-Seidel sweeps, the brute-force twin of the compiled kernel.

    Parameters
    ----------
    W : (r,k) float64 array, modified in place
    order : (s,) int array
        Rows to update, in sweep order.
    indptr, indices : CSR arrays of the row adjacency (local indices)
    steps : int
    strength : float
    """
    for _ in range(steps):
        for row in order:
            nbrs = indices[indptr[row]:indptr[row + 1]]
            if nbrs.size:
                W[row] = (1.0 - strength) * W[row] + strength * W[nbrs].mean(axis=0)


if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _gauss_seidel_compiled(W, order, indptr, indices, steps, strength):  # pragma: no cover
        k = W.shape[1]
        acc = np.empty(k)
        for _ in range(steps):
            for row in order:
                start = indptr[row]
                end = indptr[row + 1]
                if end == start:
                    continue
                acc[:] = 0.0
                for p in range(start, end):
                    nb = indices[p]
                    for c in range(k):
                        acc[c] += W[nb, c]
                inv = strength / (end - start)
                for c in range(k):
                    W[row, c] = (1.0 - strength) * W[row, c] + inv * acc[c]
else:  # pragma: no cover
    _gauss_seidel_compiled = gauss_seidel_python


def smooth(weights, F, region, steps, strength, kernel=None):
    """Smooth the weights of the ``region`` rows; the input is not modified.

    Parameters
    ----------
    weights : (n,J) scipy.sparse.csr_matrix
    F : (m,3) int array
    region : (n,) bool array
    steps : int
    strength : float
    kernel : callable, optional
        Sweep implementation (defaults to the compiled one); tests pass
        :func:`gauss_seidel_python` to cross-check.

    Returns
    -------
    smoothed : (n,J) scipy.sparse.csr_matrix
        A new matrix; rows outside ``region`` are unchanged.
    """
    if steps <= 0 or not region.any():
        return weights
    kernel = kernel or _gauss_seidel_compiled
    n = weights.shape[0]
    A = adjacency(F, n)
    region_idx = np.flatnonzero(region)
    touched = np.zeros(n, dtype=bool)
    touched[region_idx] = True
    touched[A[region_idx].indices] = True
    rows = np.flatnonzero(touched)
    local = np.full(n, -1, dtype=np.int64)
    local[rows] = np.arange(rows.size)
    block = weights[rows]
    active = np.unique(block.indices)
    dense = np.ascontiguousarray(block[:, active].toarray())
    sub = A[region_idx][:, rows].tocsr()  # neighbours of region rows, local column ids
    # Local adjacency with one row per touched vertex; untouched-by-sweep rows have no entries.
    indptr = np.zeros(rows.size + 1, dtype=np.int64)
    counts = np.zeros(rows.size, dtype=np.int64)
    counts[local[region_idx]] = np.diff(sub.indptr)
    indptr[1:] = np.cumsum(counts)
    indices = np.empty(indptr[-1], dtype=np.int64)
    for_order = local[region_idx]
    # region_idx is sorted, so sub rows are in the same order as for_order.
    starts = indptr[for_order]
    lengths = np.diff(sub.indptr)
    flat_pos = np.repeat(starts - sub.indptr[:-1], lengths) + np.arange(sub.indices.size)
    indices[flat_pos] = sub.indices
    kernel(dense, for_order, indptr, indices, int(steps), float(strength))
    replaced = sp.csr_matrix(
        (dense[local[region_idx]].ravel(),
         (np.repeat(region_idx, active.size), np.tile(active, region_idx.size))),
        shape=weights.shape,
    )
    keep = sp.diags((~region).astype(np.float64)) @ weights
    result = (keep + replaced).tocsr()
    result.eliminate_zeros()
    return result
