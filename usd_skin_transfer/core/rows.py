"""Rows of a sparse weight matrix: replaced all at once (the input left as it was), or built from a solve."""

import numpy as np
import scipy.sparse as sp


def set_rows(W, rows, values):
    """Copy of csr ``W`` with ``rows`` ((r,) int) replaced by csr ``values`` ((r,J)).

    Parameters
    ----------
    W : (n,J) csr matrix
    rows : (r,) int array, distinct
    values : (r,J) csr matrix

    Returns
    -------
    (n,J) csr matrix
    """
    if rows.size == W.shape[0]:  # every row replaced (a relaxed garment): only their order to undo
        values = sp.csr_matrix(values)
        return values if np.array_equal(rows, np.arange(rows.size)) else values[np.argsort(rows)]
    keep = np.ones(W.shape[0])
    keep[rows] = 0.0
    scatter = sp.csr_matrix((np.ones(rows.size), (rows, np.arange(rows.size))), shape=(W.shape[0], rows.size))
    return (sp.diags(keep) @ W + scatter @ values).tocsr()


def dense_rows_as_csr(X, columns, n_columns):
    """(r,a) dense rows on ``columns`` as an (r,n_columns) csr matrix, exact zeros dropped.

    Built straight from the row-major values: a solved block is nearly full, so
    this skips the scan for non-zeros that a dense-to-sparse conversion makes.

    Parameters
    ----------
    X : (r,a) float array
    columns : (a,) int array
    n_columns : int

    Returns
    -------
    (r,n_columns) csr matrix
    """
    r, a = X.shape
    index = np.int32 if r * a < np.iinfo(np.int32).max else np.int64
    M = sp.csr_matrix((np.ascontiguousarray(X).ravel(), np.tile(columns.astype(index), r),
                       np.arange(0, r * a + 1, a, dtype=index)), shape=(r, n_columns))
    M.eliminate_zeros()
    return M


__all__ = ["dense_rows_as_csr", "set_rows"]
