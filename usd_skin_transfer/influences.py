"""Engine-ready influences: non-negative, at most K per point, rows summing to 1.

Two pruning modes. ``hard`` keeps the K largest weights of each row (what
engines do on import). ``smooth`` subtracts the (K+1)-th largest weight from
the row before clipping at zero: the result is continuous in the weights, so
two neighbouring vertices whose K-th and (K+1)-th joints swap places do not
jump, which is what tears edges after a hard cut.
"""

import numpy as np
import scipy.sparse as sp

from .settings import TOLERANCES


def _row_ranks(W):
    """Rank (0 = largest) of each stored entry within its row; W is canonical CSR."""
    rows = np.repeat(np.arange(W.shape[0]), np.diff(W.indptr))
    order = np.lexsort((-W.data, rows))
    ranks = np.empty(W.nnz, dtype=np.int64)
    ranks[order] = np.arange(W.nnz) - W.indptr[rows[order]]
    return rows, ranks


def normalize_rows(W):
    """Scale each row to sum to 1; all-zero rows stay zero.

    Parameters
    ----------
    W : (n,J) scipy.sparse.csr_matrix

    Returns
    -------
    W : (n,J) scipy.sparse.csr_matrix, a new matrix
    """
    sums = np.asarray(W.sum(axis=1)).ravel()
    scale = np.divide(1.0, sums, out=np.zeros_like(sums), where=sums > 0)
    return (sp.diags(scale) @ W).tocsr()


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
    W = sp.csr_matrix(W, dtype=np.float64, copy=True)
    W.data[W.data < 0] = 0.0
    W.eliminate_zeros()
    W = normalize_rows(W)
    W.sum_duplicates()
    rows, ranks = _row_ranks(W)
    if mode == "smooth":
        cut = np.zeros(W.shape[0])
        at_cut = ranks == max_influences
        cut[rows[at_cut]] = W.data[at_cut]
        W.data = W.data - cut[rows]
    W.data[ranks >= max_influences] = 0.0
    W.data[W.data < TOLERANCES.weight_floor] = 0.0
    W.eliminate_zeros()
    return normalize_rows(W)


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
