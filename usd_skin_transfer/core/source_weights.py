"""The body's weights as the match reads them: sparse, canonical, every point weighted.

Bodies arrive dense or sparse, with explicit zeros, and sometimes with points no one
painted. The match blends a row per corner of the closest face, so each row here is in
column order with no stored zeros, and a point with no positive weight takes its
nearest weighted neighbour's.
"""

import logging

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ..errors import InputError
from .geometry import mesh_edges
from .nearest import nearest_shares

log = logging.getLogger(__name__)


def canonical_weights(V, F, W):
    """The body's weights, checked, as a canonical csr matrix with every point weighted.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array, indices checked
    W : (n,J) dense array or scipy.sparse matrix

    Returns
    -------
    W : (n,J) float64 csr matrix
        Column-ordered rows without stored zeros; see :func:`filled_unweighted`.

    Raises
    ------
    InputError
        Wrong shape, NaN or infinite weights, or no positive weight anywhere.
    """
    return filled_unweighted(V, F, _as_sparse(W, len(V)))


def _as_sparse(W, n):
    if sp.issparse(W):
        W = sp.csr_matrix(W, dtype=np.float64, copy=True)
    else:  # straight from the non-zeros: a dense copy would double the peak for a small garment
        W = np.asarray(W)
        if W.ndim != 2:
            raise InputError(f"body weights must be (n,J), got shape {W.shape}")
        rows, cols = np.nonzero(W)  # row-major: already csr order
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=W.shape[0]))])
        W = sp.csr_matrix((W[rows, cols].astype(np.float64), cols.astype(np.int32), indptr), shape=W.shape)
    W.sum_duplicates()  # canonical: the compiled blend reads each row's entries once, in column order
    if W.shape[0] != n:
        raise InputError(f"body weights have {W.shape[0]} rows for {n} body points")
    if W.nnz and not np.all(np.isfinite(W.data)):
        raise InputError("body weights contain NaN or infinite values")
    return W


def filled_unweighted(V, F, W):
    """Body points with no positive weight take their nearest weighted body point's weights.

    UsdSkel poses a point with no weight at the origin, so a garment point copying one
    would collapse there. Nearest along the body's edges, as a flood
    fill would go, so an unpainted inner thigh takes its own leg's weights and not the
    other leg's a little closer through the air; a piece with no weighted point takes the
    nearest one in space (equidistant ones sharing).

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    W : (n,J) csr matrix

    Returns
    -------
    W : (n,J) csr matrix
        ``W`` itself when every point has a positive weight.
    """
    weighted = np.diff((W > 0).tocsr().indptr) > 0
    if weighted.all():
        return W
    if not weighted.any():
        raise InputError("body has no positive weight on any point")
    empty = np.flatnonzero(~weighted)
    log.info("%d of %d body points have no weight; they take the nearest weighted point's", empty.size, len(V))
    sources = np.flatnonzero(weighted)
    nearest = _nearest_along_edges(V, F, sources)[empty]
    reached = np.flatnonzero(nearest >= 0)
    rows, cols, share = [reached], [nearest[reached]], [np.ones(reached.size)]
    apart = np.flatnonzero(nearest < 0)
    if apart.size:
        shares = nearest_shares(V[sources], V[empty[apart]])[1].tocoo()
        rows, cols, share = rows + [apart[shares.row]], cols + [sources[shares.col]], share + [shares.data]
    copies = sp.csr_matrix((np.concatenate(share), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(empty.size, len(V)))
    put = sp.csr_matrix((np.ones(empty.size), (empty, np.arange(empty.size))), shape=(len(V), empty.size))
    filled = (sp.diags(weighted.astype(np.float64)) @ W + put @ (copies @ W)).tocsr()
    filled.eliminate_zeros()
    filled.sum_duplicates()
    return filled


def _nearest_along_edges(V, F, sources):
    """(n,) the nearest of ``sources`` to each point along the mesh's edges; -1 where none is reached."""
    edges, _ = mesh_edges(F)
    length = np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)
    # csgraph reads a stored zero as no edge: coincident points stay joined.
    length = np.maximum(length, np.finfo(np.float64).tiny)
    graph = sp.csr_matrix((length, (edges[:, 0], edges[:, 1])), shape=(len(V), len(V)))
    dist, _, nearest = csgraph.dijkstra(graph, directed=False, indices=sources, min_only=True,
                                        return_predecessors=True)
    return np.where(np.isfinite(dist), nearest, -1)
