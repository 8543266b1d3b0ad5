"""Rows of a sparse weight matrix replaced all at once, the input left as it was."""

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
    keep = np.ones(W.shape[0])
    keep[rows] = 0.0
    scatter = sp.csr_matrix((np.ones(rows.size), (rows, np.arange(rows.size))), shape=(W.shape[0], rows.size))
    return (sp.diags(keep) @ W + scatter @ values).tocsr()


__all__ = ["set_rows"]
