"""Engine-ready influences: non-negative, at most K per point, rows summing to 1.

Two pruning modes. ``hard`` keeps the K largest weights of each row (what
engines do on import). ``smooth`` subtracts a cut from the row before clipping
at zero, at least its (K+1)-th largest weight: the result is continuous in the
weights, so two neighbouring vertices whose K-th and (K+1)-th joints swap
places do not jump, which is what tears edges after a hard cut. (Where a
row's top K joints tie with the next, the cut empties it; such a row takes the
hard cut instead, the least jump there is.) Influences under 1 %
(``TOLERANCES.weight_floor``) are then faded out, as engines' "prune small
weights" does, but continuously (:func:`fade_small`).
"""

import numpy as np
import scipy.sparse as sp

from ..settings import TOLERANCES
from .native import influence_loops, jit


def _row_ranks(W, min_count=0):
    """Rank (0 = largest, ties by column) of each stored entry within its row.

    Parameters
    ----------
    W : (n,J) scipy.sparse.csr_matrix, canonical
    min_count : int
        Rows with at most this many entries are not ranked (their ranks are
        their positions): a caller that only cuts at rank ``min_count`` needs
        no order there.

    Returns
    -------
    rows : (nnz,) int64 array
        Row of each stored entry.
    ranks : (nnz,) int64 array
    """
    counts = np.diff(W.indptr)
    rows = np.repeat(np.arange(W.shape[0]), counts)
    ranks = np.arange(W.nnz) - W.indptr[rows]
    # Rows are contiguous in CSR: rows of equal length form a dense block whose
    # stable per-row argsort gives the order of a full lexsort at a fraction of its cost.
    by_count = np.argsort(counts, kind="stable")
    sorted_counts = counts[by_count]
    lengths = np.arange(max(min_count + 1, 2), sorted_counts[-1] + 1 if counts.size else 0)
    lows = np.searchsorted(sorted_counts, lengths, "left")
    highs = np.searchsorted(sorted_counts, lengths, "right")
    for c, lo, hi in zip(lengths, lows, highs):
        if hi > lo:
            ranks[W.indptr[by_count[lo:hi], None] + np.arange(c)] = _block_ranks(W.data, W.indptr[by_count[lo:hi]], c)
    return rows, ranks


def _block_ranks(data, starts, c):
    """(r,c) ranks of the ``c`` entries starting at each of ``starts`` ((r,) int)."""
    order = np.argsort(-data[starts[:, None] + np.arange(c)], axis=1, kind="stable")
    ranks = np.empty_like(order)
    np.put_along_axis(ranks, order, np.arange(c)[None, :], axis=1)
    return ranks


def normalize_rows(W):
    """Scale each row to sum to 1; all-zero rows stay zero.

    Parameters
    ----------
    W : (n,J) scipy.sparse.csr_matrix

    Returns
    -------
    W : (n,J) scipy.sparse.csr_matrix, a new matrix
    """
    W = sp.csr_matrix(W)
    sums = np.asarray(W.sum(axis=1)).ravel()
    scale = np.divide(1.0, sums, out=np.zeros_like(sums), where=sums > 0)
    # The same single product per entry as diag(scale) @ W, without a sparse matmat.
    out = W.copy()
    out.data = out.data * np.repeat(scale, np.diff(out.indptr))
    out.eliminate_zeros()  # as the matmat would: an underflow is no entry
    return out


def limit_influences(W, max_influences, mode="smooth"):
    """Clamp negatives, prune to ``max_influences`` per row, renormalise.

    Parameters
    ----------
    W : (n,J) scipy.sparse matrix
    max_influences : int
        K ≥ 1.
    mode : str
        ``"smooth"`` or ``"hard"`` (see module docstring).

    Returns
    -------
    W : (n,J) scipy.sparse.csr_matrix
        Non-negative, ≤ K non-zeros per row, rows sum to 1 (or 0 if all-zero).
    """
    W = sp.csr_matrix(W, dtype=np.float64)  # _limit leaves it as it is
    pruned = _limit(W, max_influences, mode)
    if mode == "smooth":
        pruned = _refill_emptied(pruned, W, max_influences)
    return pruned


def _refill_emptied(pruned, W, max_influences):
    """Rows the smooth cut emptied (their top joints tie) take the hard cut of their own weights.

    At such a tie no choice of at most K joints is continuous, so the hard cut,
    which stays near the row's weights, is the least jump there is.
    """
    rows = np.flatnonzero(np.diff(pruned.indptr) == 0)
    if rows.size:
        rows = rows[W[rows].max(axis=1).toarray().ravel() > 0]  # rows with a weight to keep
    if rows.size == 0:
        return pruned
    hard = _limit(W[rows], max_influences, "hard").tocoo()
    return (pruned + sp.csr_matrix((hard.data, (rows[hard.row], hard.col)), shape=pruned.shape)).tocsr()


def _limit(W, max_influences, mode):
    """The cut itself; csr ``W`` is not modified."""
    smooth = mode == "smooth"
    if jit.worth_it(W.nnz, "entries"):
        if not W.has_canonical_format:  # the loop only reads: a canonical W needs no copy (a relaxed 1M: 550 MB)
            W = W.copy()
            W.sum_duplicates()
        arrays = jit.compiled(influence_loops.limit_rows)(
            W.indptr, W.indices, W.data, int(max_influences), smooth, float(TOLERANCES.weight_floor))
        return sp.csr_matrix(arrays[::-1], shape=W.shape)
    W = W.copy()
    W.data[W.data < 0] = 0.0
    W.eliminate_zeros()
    W = normalize_rows(W)
    W.sum_duplicates()
    rows, ranks = _row_ranks(W, max_influences)
    if smooth:
        cut = np.zeros(W.shape[0])
        at_cut = ranks == max_influences
        cut[rows[at_cut]] = W.data[at_cut]
        W.data = np.maximum(W.data - cut[rows], 0.0)
    W.data[ranks >= max_influences] = 0.0
    W.data = fade_small(W.data, TOLERANCES.weight_floor)
    W.eliminate_zeros()
    return normalize_rows(W)


def fade_small(weights, floor):
    """Drop weights under ``floor`` and ramp those up to ``2·floor`` back in.

    ``w → 0`` below the floor, ``2(w − floor)`` up to twice the floor, ``w``
    above: continuous, so a weight at the floor cannot flip between kept and
    dropped under rounding (a hard cut would make the result jump by the floor).

    Parameters
    ----------
    weights : (k,) float array
    floor : float

    Returns
    -------
    faded : (k,) float array
    """
    ramp = np.where(weights > floor, 2.0 * (weights - floor), 0.0)
    return np.where(weights < 2.0 * floor, ramp, weights)


def pack_influences(W, width):
    """Pack sparse rows into fixed-width (index, weight) arrays sorted by weight.

    Parameters
    ----------
    W : (n,J) scipy.sparse.csr_matrix
        At most ``width`` non-zeros per row.
    width : int
        elementSize of the UsdSkel primvars.

    Returns
    -------
    indices : (n,width) int32 array, padding 0
    weights : (n,width) float32 array, padding 0, descending per row
    """
    W = sp.csr_matrix(W)
    W.sum_duplicates()
    n = W.shape[0]
    rows, ranks = _row_ranks(W)
    if ranks.size and ranks.max() >= width:
        raise ValueError(f"a row has {ranks.max() + 1} influences, more than {width}")
    indices = np.zeros((n, width), dtype=np.int32)
    weights = np.zeros((n, width), dtype=np.float32)
    indices[rows, ranks] = W.indices
    weights[rows, ranks] = W.data
    return indices, weights
