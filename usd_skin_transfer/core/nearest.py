"""A copy from the nearest points, equidistant ones sharing it.

Copies from the nearest point (points in no face, pieces anchored to their nearest
weighted part, body points no one painted) must not depend on which of several
equidistant points a k-d tree returns first: on a regular grid that is rounding, and a
rigid motion or a renumbering would change the result.
"""

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..settings import TOLERANCES

# Nearest weighted points looked at for each point (equidistant ones share the copy).
_TIED_NEIGHBOURS = 8


def nearest_shares(V_from, V_query):
    """Each query point's distance to its nearest ``V_from`` point, and who shares its copy.

    Equidistant nearest points (a regular grid) share the copy equally, so rounding
    under a rigid motion cannot pick a different one.

    Parameters
    ----------
    V_from : (k,3) float array, k ≥ 1
    V_query : (q,3) float array

    Returns
    -------
    dist : (q,) float array
    shares : (q,k) csr matrix
        Rows summing to 1 over each query's tied nearest points.
    """
    k = min(_TIED_NEIGHBOURS, len(V_from))
    dist, nearest = cKDTree(V_from).query(V_query, k=k)
    dist, nearest = dist.reshape(len(V_query), k), nearest.reshape(len(V_query), k)
    tied = dist <= dist[:, :1] * (1.0 + TOLERANCES.tie) + np.finfo(float).tiny
    share = tied / tied.sum(axis=1, keepdims=True)
    rows = np.repeat(np.arange(len(V_query)), k)
    shares = sp.csr_matrix((share.ravel(), (rows, nearest.ravel())), shape=(len(V_query), len(V_from)))
    shares.eliminate_zeros()
    return dist[:, 0], shares
