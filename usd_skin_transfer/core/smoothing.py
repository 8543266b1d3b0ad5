"""Smoothing of the inpainted region and its neighbourhood (step 3 of the paper).

The region (:mod:`.neighbourhood`) is every inpainted vertex plus every vertex
within geodesic (edge-path) distance D of one; the sweeps are
``w_i ← (1 − s)·w_i + s·mean(w_j, j ∈ 1-ring)``, compiled with numba (small
regions: one scipy sparse product per sweep, the same iteration). They are
Jacobi sweeps, every point reading the last sweep's weights, so the result does
not depend on the order of the points: the paper's sample sweeps in place in
vertex order, and renumbering a garment's points moved its weights by up to 0.013.
Only the rows touched (region and its 1-ring) and the joints non-zero there
are gathered into a dense block, so the cost does not grow with J.
"""

import contextlib
import logging
from concurrent import futures

import numpy as np
import scipy.sparse as sp

from .native import jit, weight_loops
from .neighbourhood import adjacency

log = logging.getLogger(__name__)

# A sweep's rows are independent; from this many, chunks of them run on a thread each.
_PARALLEL_ROWS = 50_000


def jacobi_python(W, order, indptr, indices, steps, strength):
    """Plain-Python Jacobi sweeps, the brute-force twin of the compiled kernel.

    Parameters
    ----------
    W : (r,k) float64 array, modified in place
    order : (s,) int array
        Rows to update.
    indptr, indices : CSR arrays of the row adjacency (local indices)
    steps : int
    strength : (r,) float64 array
        Blend factor of each row.
    """
    for _ in range(steps):
        previous = W.copy()
        for row in order:
            nbrs = indices[indptr[row]:indptr[row + 1]]
            if nbrs.size:
                W[row] = (1.0 - strength[row]) * previous[row] + strength[row] * previous[nbrs].mean(axis=0)


def jacobi_compiled(W, order, indptr, indices, steps, strength):
    """The same sweeps compiled (numba, imported on first need); large regions in chunks, a thread each.

    Parameters
    ----------
    W : (r,k) float64 array, modified in place
    order : (s,) int array
    indptr, indices : CSR arrays of the row adjacency (local indices)
    steps : int
    strength : (r,) float64 array
    """
    sweep = jit.compiled(weight_loops.jacobi_sweep)
    # Two buffers swapped each sweep, started so that the last sweep writes into W;
    # rows outside ``order`` are the same in both.
    read, write = (W.copy(), W) if steps % 2 == 1 else (W, W.copy())
    threads = jit.thread_count() if order.size >= _PARALLEL_ROWS else 1
    chunks = np.array_split(order, threads)
    # One chunk runs inline: a thread pool costs about 1 ms a call, more than a small sweep.
    with futures.ThreadPoolExecutor(max_workers=threads) if threads > 1 else contextlib.nullcontext() as pool:
        run = map if pool is None else pool.map
        for _ in range(steps):
            list(run(lambda rows: sweep(read, write, rows, indptr, indices, strength), chunks))
            read, write = write, read


def jacobi_sparse(W, order, indptr, indices, steps, strength):
    """The same sweeps, each one sparse product with the neighbour-mean operator (scipy).

    Parameters
    ----------
    W : (r,k) float64 array, modified in place
    order : (s,) int array
    indptr, indices : CSR arrays of the row adjacency (local indices)
    steps : int
    strength : (r,) float64 array
    """
    r = W.shape[0]
    counts = np.diff(indptr)
    swept = np.zeros(r)
    rows = order[counts[order] > 0]
    swept[rows] = strength[rows]
    scale = np.divide(swept, counts, out=np.zeros(r), where=counts > 0)
    mean = sp.csr_matrix((np.repeat(scale, counts), indices, indptr), shape=(r, r))
    keep = (1.0 - swept)[:, None]
    for _ in range(steps):
        W[:] = keep * W + mean @ W


def _default_kernel(cells):
    if cells < jit.THRESHOLDS.sweep_cells and not jit.numba_loaded():
        return jacobi_sparse
    return jacobi_compiled


def smooth(weights, F, region, steps, strength, kernel=None, adjacency_matrix=None):
    """Smooth the weights of the ``region`` rows; the input is not modified.

    Parameters
    ----------
    weights : (n,J) scipy.sparse.csr_matrix
    F : (m,3) int array
    region : (n,) bool array
    steps : int
    strength : float or (n,) float array
        Blend factor of one sweep, for every point or per point.
    kernel : callable, optional
        Sweep implementation; by default the compiled one, or for small regions
        (while numba is not loaded) :func:`jacobi_sparse`. Tests pass
        :func:`jacobi_python` to cross-check.
    adjacency_matrix : (n,n) scipy.sparse.csr_matrix, optional
        :func:`adjacency` of ``F``, when the caller already has it.

    Returns
    -------
    smoothed : (n,J) scipy.sparse.csr_matrix
        A new matrix; rows outside ``region`` are unchanged (explicit zeros dropped).
    """
    if steps <= 0 or not region.any():
        return weights
    weights = _canonical(weights)
    n = weights.shape[0]
    A = adjacency(F, n) if adjacency_matrix is None else adjacency_matrix
    region_idx = np.flatnonzero(region)
    starts, ends = A.indptr[region_idx], A.indptr[region_idx + 1]
    neighbours = A.indices[_ranges(starts, ends)]
    touched = region.copy()
    touched[neighbours] = True
    rows = np.flatnonzero(touched)
    local = np.full(n, -1, dtype=np.int64)
    local[rows] = np.arange(rows.size)
    dense, active = _dense_block(weights, rows)
    kernel = kernel or _default_kernel(dense.size)
    # Local adjacency with one row per touched vertex; rows outside the region
    # have no entries. Neighbour order is kept, so the sums are bit-identical.
    order = local[region_idx]
    counts = np.zeros(rows.size, dtype=np.int64)
    counts[order] = ends - starts
    indptr = np.concatenate([[0], np.cumsum(counts)])
    indices = local[neighbours]  # region rows are ascending, so already in indptr order
    local_strength = np.broadcast_to(np.asarray(strength, dtype=np.float64), (n,))[rows].copy()
    kernel(dense, order, indptr, indices, int(steps), local_strength)
    if jit.numba_loaded():  # one pass instead of a dozen over every entry
        arrays = jit.compiled(weight_loops.replace_rows)(
            weights.indptr, weights.indices, weights.data, region, dense, order, active.astype(weights.indices.dtype)
        )
        return sp.csr_matrix(arrays[::-1], shape=weights.shape)
    return _replace_rows(weights, region, dense[order], active)


def _dense_block(W, rows):
    """Rows of canonical csr ``W`` as a dense block over the joints they use.

    Returns
    -------
    dense : (r,a) float64 array, C order
    active : (a,) int64 array, ascending
    """
    starts, ends = W.indptr[rows], W.indptr[rows + 1]
    entries = _ranges(starts, ends)
    cols = W.indices[entries]
    used = np.zeros(W.shape[1], dtype=bool)
    used[cols] = True
    active = np.flatnonzero(used)
    slot = np.cumsum(used) - 1
    if jit.numba_loaded():  # a row-by-row fill instead of a scattered one
        gather = jit.compiled(weight_loops.gather_rows)
        return gather(W.indptr, W.indices, W.data, rows, slot, active.size), active
    dense = np.zeros((rows.size, active.size))
    dense[np.repeat(np.arange(rows.size), ends - starts), slot[cols]] = W.data[entries]
    return dense, active


def _canonical(W):
    W = sp.csr_matrix(W)
    if not W.has_canonical_format:
        W = W.copy()
        W.sum_duplicates()
    return W


def _ranges(starts, ends):
    """Concatenation of ``arange(s, e)`` for each pair ((r,) int arrays)."""
    lengths = ends - starts
    offsets = np.repeat(starts - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
    return offsets + np.arange(int(lengths.sum()))


def _replace_rows(W, region, values, columns):
    """Copy of canonical csr ``W`` with the ``region`` rows set to dense ``values``.

    Parameters
    ----------
    W : (n,J) scipy.sparse.csr_matrix, canonical
    region : (n,) bool array
    values : (r,a) float64 array
        New rows, one per region row in ascending order, for ``columns``.
    columns : (a,) int array, ascending

    Returns
    -------
    W : (n,J) scipy.sparse.csr_matrix, canonical, without explicit zeros
    """
    # Each row comes from one side only, so every entry's slot is its index on
    # its own side plus the other side's entries in the rows before it.
    counts = np.diff(W.indptr)
    keep = ~np.repeat(region, counts)
    if np.all(W.data != 0):  # the usual case: per-row counts, no cumsum over every entry
        kept_ptr = np.concatenate([[0], np.cumsum(np.where(region, 0, counts))])
    else:
        keep &= W.data != 0
        kept_ptr = np.concatenate([[0], np.cumsum(keep)])[W.indptr]
    nonzero = values != 0
    counts = np.zeros(W.shape[0], dtype=np.int64)  # new entries per row
    counts[region] = nonzero.sum(axis=1)
    new_ptr = np.concatenate([[0], np.cumsum(counts)])
    indptr = kept_ptr + new_ptr
    data = np.empty(indptr[-1])
    indices = np.empty(indptr[-1], dtype=W.indices.dtype)
    slots = np.arange(kept_ptr[-1]) + np.repeat(new_ptr[:-1], np.diff(kept_ptr))
    data[slots], indices[slots] = W.data[keep], W.indices[keep]
    slots = np.arange(new_ptr[-1]) + np.repeat(kept_ptr[:-1], counts)
    data[slots] = values[nonzero]
    indices[slots] = np.broadcast_to(columns.astype(W.indices.dtype), values.shape)[nonzero]
    return sp.csr_matrix((data, indices, indptr), shape=W.shape)
