"""The body's weights as the match reads them: sparse, canonical, every point weighted.

Bodies arrive dense or sparse, with explicit zeros, and sometimes with points no one
painted. The match blends a row per corner of the closest face, so each row here is in
column order with no stored zeros, and a point with no positive weight gets weights
inpainted from the painted ones.
"""

import logging

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as splinalg
from scipy.sparse import csgraph

from ..errors import InputError
from ..settings import TOLERANCES
from .geometry import mesh_edges
from .laplacian import cotangent_laplacian
from .nearest import nearest_shares
from .rows import set_rows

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
    """Body points with no positive weight get weights inpainted from the painted ones.

    UsdSkel poses a point with no weight at the origin, so a garment point copying one
    would collapse there. Where the unpainted points connect to painted ones along the
    body's edges, their weights are harmonic (−L X = 0 there, the painted rows fixed): an
    unpainted band blends smoothly from one rim to the other, and an unpainted inner thigh
    takes its own leg's weights, not the other leg's a little closer through the air. A
    spring of ``TOLERANCES.factor_shift`` of the diagonal toward the nearest painted point
    along the edges keeps every region solvable. A piece with no painted point takes the
    nearest weights in space (equidistant ones sharing).

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    W : (n,J) csr matrix

    Returns
    -------
    W : (n,J) csr matrix
        ``W`` itself when every point has a positive weight; else rows summing to 1 where
        the painted rows they come from do.
    """
    weighted = np.diff((W > 0).tocsr().indptr) > 0
    if weighted.all():
        return W
    if not weighted.any():
        raise InputError("body has no positive weight on any point")
    empty = np.flatnonzero(~weighted)
    log.info("%d of %d body points have no weight; they are inpainted from the painted ones", empty.size, len(V))
    sources = np.flatnonzero(weighted)
    nearest = nearest_along_edges(V, F, weighted)[0][empty]
    reached, apart = empty[nearest >= 0], empty[nearest < 0]
    rows = [_harmonic(V, F, W, reached, sources, nearest[nearest >= 0])] if reached.size else []
    if apart.size:
        rows.append(nearest_shares(V[sources], V[apart])[1] @ W[sources])
    filled = set_rows(W, np.concatenate([reached, apart]), sp.vstack(rows).tocsr())
    filled.eliminate_zeros()
    filled.sum_duplicates()
    return filled


def _harmonic(V, F, W, unknown, sources, nearest):
    """(u,J) csr harmonic weights of the ``unknown`` points, the ``sources`` rows fixed.

    ``nearest`` (u,) is each unknown point's nearest source along the edges, the spring's
    anchor. Negative values (a cotangent weight may be negative) are cut and rows rescaled.
    """
    F = np.asarray(F)
    around = np.zeros(len(V), dtype=bool)
    around[unknown] = True
    # The rows of the unknown points need only their own faces.
    L_rows = cotangent_laplacian(V, F[around[F].any(axis=1)])[unknown]
    A = -L_rows[:, unknown]
    diagonal = A.diagonal()
    spring = TOLERANCES.factor_shift * (diagonal + np.abs(diagonal).mean() + np.finfo(np.float64).tiny)
    anchors = W[nearest].toarray()
    rhs = (L_rows[:, sources] @ W[sources]).toarray() + spring[:, None] * anchors
    X = splinalg.splu((A + sp.diags(spring)).tocsc()).solve(rhs).reshape(len(unknown), -1)
    X = np.clip(X, 0.0, None)
    X[X < TOLERANCES.weight_floor] = 0.0
    sums = X.sum(axis=1, keepdims=True)
    return sp.csr_matrix(np.divide(X, sums, out=anchors, where=sums > 0))


def nearest_along_edges(V, F, weighted):
    """Each unweighted point's nearest weighted point along the mesh's edges.

    The nearest is always on the rim of the unweighted region (a path to any weighted
    point meets the rim first), so only the faces that touch an unweighted point count.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    weighted : (n,) bool array

    Returns
    -------
    nearest : (n,) int64 array
        -1 at weighted points and where no weighted point is reached.
    dist : (n,) float array
        The path's length; inf where ``nearest`` is -1.
    """
    F = np.asarray(F)
    edges, _ = mesh_edges(F[~weighted[F].all(axis=1)])
    edges = edges[~(weighted[edges[:, 0]] & weighted[edges[:, 1]])]
    rim = np.unique(edges[weighted[edges]])
    nearest, dist = np.full(len(V), -1, dtype=np.int64), np.full(len(V), np.inf)
    if rim.size == 0:
        return nearest, dist
    length = np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)
    # csgraph reads a stored zero as no edge: coincident points stay joined.
    length = np.maximum(length, np.finfo(np.float64).tiny)
    graph = sp.csr_matrix((length, (edges[:, 0], edges[:, 1])), shape=(len(V), len(V)))
    found, _, source = csgraph.dijkstra(graph, directed=False, indices=rim, min_only=True, return_predecessors=True)
    reached = np.isfinite(found) & ~weighted
    nearest[reached], dist[reached] = source[reached], found[reached]
    return nearest, dist
