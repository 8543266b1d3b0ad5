"""The plain method of Abdrashitov et al. 2023, as the authors' Python sample does it.

"Robust Skin Weights Transfer via Weight Inpainting" (SIGGRAPH Asia 2023 TC).
This module is the *baseline*: it reproduces the behaviour of the authors'
Python sample (adapted to libigl 2.6) stage by stage, including the details
that change the output:

* matching: closest point on the body (``igl.point_mesh_squared_distance``),
  barycentric interpolation of weights and vertex normals, accepted when
  ``sqrD <= D**2`` and ``degrees(arccos(dot(n1, n2))) <= max_angle`` with *no*
  clipping of the dot product, so a NaN angle (zero normal, dot > 1 by
  rounding) means "unmatched"; ``D = 0.05 * bbox diagonal`` of the garment;
* inpainting: ``L = 2 * cotmatrix``, Voronoi mass, ``Q = -L + L M^-1 L``,
  ``igl.min_quad_with_fixed(Q, 0, known, W_known, -, -, pd=True)`` on every
  joint column;
* smoothing region: the unmatched vertices plus, for each unmatched seed in
  index order, the not-yet-marked vertices reachable from it through
  not-yet-marked vertices closer than D (strictly) to the *seed* (order
  dependent);
* smoothing: ``steps`` in-place Gauss-Seidel sweeps in vertex-index order,
  ``w_i <- (1 - alpha) w_i + alpha * mean(w_j, j in 1-ring)``.

It is written to be obviously correct, not fast (per-vertex Python loops); the
production path lives in :mod:`usd_skin_transfer.transfer` and is checked
against these functions stage by stage.  No influence limiting and no
renormalisation happen here.
"""

import logging

import igl
import numpy as np
import scipy.sparse as sp

log = logging.getLogger(__name__)

#: The sample's matching distance as a fraction of the garment's bbox diagonal.
DISTANCE_RATIO = 0.05
#: The sample's normal threshold in degrees.
ANGLE_DEGREES = 30.0
#: The sample's number of smoothing sweeps and blend factor.
SMOOTH_STEPS = 10
SMOOTH_ALPHA = 0.2


def _as_dense(W):
    """Return weights as a C-contiguous float64 array (densifies scipy sparse)."""
    if sp.issparse(W):
        W = W.toarray()
    return np.ascontiguousarray(W, dtype=np.float64)


def _as_mesh(V, F):
    """Return ``(V (n,3) float64, F (m,3) int64)`` contiguous copies for igl."""
    return (np.ascontiguousarray(V, dtype=np.float64),
            np.ascontiguousarray(F, dtype=np.int64))


def reference_distance(V_garment, ratio=DISTANCE_RATIO):
    """Matching distance D of the sample.

    Parameters
    ----------
    V_garment : (n, 3) float array
        Garment (target) vertices.
    ratio : float
        Fraction of the bounding-box diagonal.

    Returns
    -------
    float
        ``ratio * igl.bounding_box_diagonal(V_garment)``.
    """
    return ratio * igl.bounding_box_diagonal(np.ascontiguousarray(V_garment, dtype=np.float64))


def interpolate_barycentric(A, B, I, F):
    """Interpolate per-vertex attributes at points given by triangle and barycentrics.

    Parameters
    ----------
    A : (nb, k) float array or scipy sparse matrix
        Per-vertex attributes of the body; of a sparse matrix only the
        gathered rows are densified.
    B : (n, 3) float array
        Barycentric coordinates of each point in its triangle.
    I : (n,) int array
        Triangle index of each point.
    F : (mb, 3) int array
        Body triangles.

    Returns
    -------
    (n, k) float array
        ``A[F[I,0]] * B[:,0] + A[F[I,1]] * B[:,1] + A[F[I,2]] * B[:,2]`` (the
        sample's summation order).
    """
    Fc = np.asarray(F)[I]
    return (_rows(A, Fc[:, 0]) * B[:, 0:1] + _rows(A, Fc[:, 1]) * B[:, 1:2]
            + _rows(A, Fc[:, 2]) * B[:, 2:3])


def _rows(A, index):
    """Rows ``A[index]`` as a dense array (a sparse ``*`` would be a matrix product)."""
    rows = A[index]
    return rows.toarray() if sp.issparse(rows) else rows


def reference_match_test(sqrD, N_body_at, N_garment, distance, max_angle=ANGLE_DEGREES):
    """The sample's acceptance test, vectorised but with the same arithmetic.

    Parameters
    ----------
    sqrD : (n,) float array
        Squared distance of each garment vertex to the body.
    N_body_at : (n, 3) float array
        Body normal interpolated at each closest point (not normalised).
    N_garment : (n, 3) float array
        Garment vertex normals (not normalised).
    distance : float
        Matching distance D.
    max_angle : float
        Largest accepted angle in degrees.

    Returns
    -------
    (n,) bool array
        ``sqrD <= D**2`` and ``degrees(arccos(dot(n1, n2))) <= max_angle``.
        No clipping: a zero normal or a dot product above 1 gives a NaN
        angle, which fails the test.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        n1 = N_body_at / np.linalg.norm(N_body_at, axis=1, keepdims=True)
        n2 = N_garment / np.linalg.norm(N_garment, axis=1, keepdims=True)
        dot = n1[:, 0] * n2[:, 0] + n1[:, 1] * n2[:, 1] + n1[:, 2] * n2[:, 2]
        angle = np.degrees(np.arccos(dot))
        return (np.asarray(sqrD) <= distance * distance) & (angle <= max_angle)


def reference_closest_point(V_body, F_body, V_garment):
    """Closest point on the body for every garment vertex.

    Parameters
    ----------
    V_body : (nb, 3) float array
    F_body : (mb, 3) int array
    V_garment : (n, 3) float array

    Returns
    -------
    sqrD : (n,) float array
        Squared distances.
    I : (n,) int64 array
        Index of the closest body triangle.
    B : (n, 3) float array
        Barycentric coordinates of the closest point in that triangle.
    """
    V_body, F_body = _as_mesh(V_body, F_body)
    V_garment = np.ascontiguousarray(V_garment, dtype=np.float64)
    sqrD, I, C = igl.point_mesh_squared_distance(V_garment, V_body, F_body)
    Fc = F_body[I]
    B = igl.barycentric_coordinates(C, V_body[Fc[:, 0]], V_body[Fc[:, 1]], V_body[Fc[:, 2]])
    return sqrD, I, B


def reference_match(V_body, F_body, W_body, V_garment, F_garment,
                    distance=None, max_angle=ANGLE_DEGREES):
    """Closest-point matching of the sample.

    Parameters
    ----------
    V_body : (nb, 3) float array
        Body vertices.
    F_body : (mb, 3) int array
        Body triangles.
    W_body : (nb, J) float array or scipy sparse
        Body skin weights.
    V_garment : (n, 3) float array
        Garment vertices, in the body's space.
    F_garment : (m, 3) int array
        Garment triangles.
    distance : float, optional
        Matching distance D; default :func:`reference_distance` of the garment.
    max_angle : float
        Normal threshold in degrees.

    Returns
    -------
    matched : (n,) bool array
        True where the closest point passes both thresholds.
    W_closest : (n, J) float array
        Body weights interpolated at every closest point (all rows, matched or not).
    """
    V_body, F_body = _as_mesh(V_body, F_body)
    V_garment, F_garment = _as_mesh(V_garment, F_garment)
    W_body = _as_dense(W_body)
    if distance is None:
        distance = reference_distance(V_garment)
    N_body = igl.per_vertex_normals(V_body, F_body)
    N_garment = igl.per_vertex_normals(V_garment, F_garment)
    sqrD, I, B = reference_closest_point(V_body, F_body, V_garment)
    W_closest = interpolate_barycentric(W_body, B, I, F_body)
    N_body_at = interpolate_barycentric(N_body, B, I, F_body)
    matched = reference_match_test(sqrD, N_body_at, N_garment, distance, max_angle)
    log.debug("reference matching: %d of %d garment vertices matched", matched.sum(), len(matched))
    return matched, W_closest


def reference_quadratic(V_garment, F_garment):
    """The sample's inpainting energy matrix.

    Parameters
    ----------
    V_garment : (n, 3) float array
    F_garment : (m, 3) int array

    Returns
    -------
    (n, n) scipy.sparse.csc_matrix
        ``Q = -L + L M^-1 L`` with ``L = 2 * igl.cotmatrix`` and ``M`` the
        Voronoi mass matrix.
    """
    V_garment, F_garment = _as_mesh(V_garment, F_garment)
    L = 2 * igl.cotmatrix(V_garment, F_garment)
    M = igl.massmatrix(V_garment, F_garment, igl.MASSMATRIX_TYPE_VORONOI)
    Minv = sp.diags(1.0 / M.diagonal())
    return sp.csc_matrix(-L + L @ Minv @ L)


def reference_inpaint(V_garment, F_garment, W_closest, matched):
    """Inpaint the unmatched rows by minimising trace(W^T Q W) with matched rows fixed.

    Parameters
    ----------
    V_garment : (n, 3) float array
    F_garment : (m, 3) int array
    W_closest : (n, J) float array
        Weights; the rows where ``matched`` is True are kept fixed.
    matched : (n,) bool array

    Returns
    -------
    (n, J) float array
        Matched rows equal to ``W_closest``; the others solved by
        ``igl.min_quad_with_fixed`` (Eigen SimplicialLLT on Q_uu), all columns.

    Raises
    ------
    ValueError
        If no vertex is matched (the problem has no anchor).
    """
    W_closest = _as_dense(W_closest)
    matched = np.asarray(matched, dtype=bool)
    if matched.all():
        return W_closest.copy()
    if not matched.any():
        raise ValueError("reference_inpaint: no matched vertex, nothing to anchor the inpainting")
    n, J = W_closest.shape
    Q = reference_quadratic(V_garment, F_garment)
    known = np.flatnonzero(matched).astype(np.int64)
    return igl.min_quad_with_fixed(
        Q, np.zeros((n, J)), known, np.ascontiguousarray(W_closest[matched]),
        sp.csc_matrix((0, n)), np.zeros((0, J)), True)


def reference_smoothing_region(V_garment, F_garment, matched, distance=None, adjacency=None):
    """The sample's smoothing region (order-dependent DFS from each unmatched seed).

    Parameters
    ----------
    V_garment : (n, 3) float array
    F_garment : (m, 3) int array
    matched : (n,) bool array
    distance : float, optional
        D; default :func:`reference_distance` of the garment.
    adjacency : list of lists, optional
        ``igl.adjacency_list(F_garment)``, if already computed.

    Returns
    -------
    (n,) bool array
        Unmatched vertices, plus, for each unmatched seed in index order, the
        vertices not marked yet that are reachable from it through vertices
        not marked yet and strictly closer than D to the seed.
    """
    V = np.ascontiguousarray(V_garment, dtype=np.float64)
    if distance is None:
        distance = reference_distance(V)
    if adjacency is None:
        adjacency = igl.adjacency_list(np.ascontiguousarray(F_garment, dtype=np.int64))
    region = ~np.asarray(matched, dtype=bool)
    for seed in np.flatnonzero(region):
        p = V[seed]
        stack = [seed]
        while stack:
            v = stack.pop()
            for nn in adjacency[v]:
                if not region[nn] and np.linalg.norm(p - V[nn]) < distance:
                    region[nn] = True
                    stack.append(nn)
    return region


def reference_smooth(F_garment, W, region, steps=SMOOTH_STEPS, alpha=SMOOTH_ALPHA, adjacency=None):
    """The sample's smoothing: in-place Gauss-Seidel sweeps in vertex-index order.

    Parameters
    ----------
    F_garment : (m, 3) int array
        Garment triangles (defines the 1-rings).
    W : (n, J) float array
        Weights to smooth (not modified).
    region : (n,) bool array
        Vertices that are updated; the others only feed their neighbours.
    steps : int
        Number of sweeps.
    alpha : float
        Blend factor.
    adjacency : list of lists, optional
        ``igl.adjacency_list(F_garment)``, if already computed.

    Returns
    -------
    (n, J) float array
        Each sweep sets, for i in region in increasing order,
        ``w_i <- (1 - alpha) w_i + alpha * mean(w_j, j in 1-ring(i))`` using the
        values already updated in this sweep.  A vertex without neighbours is
        scaled by ``1 - alpha`` (what the sample's loop does).
    """
    if adjacency is None:
        adjacency = igl.adjacency_list(np.ascontiguousarray(F_garment, dtype=np.int64))
    Ws = _as_dense(W).copy()
    order = np.flatnonzero(np.asarray(region, dtype=bool))
    rings = [np.asarray(adjacency[i], dtype=np.int64) for i in order]
    for _ in range(steps):
        for i, ring in zip(order, rings):
            new = (1.0 - alpha) * Ws[i]
            if len(ring):
                new += alpha * (Ws[ring].sum(axis=0) / len(ring))
            Ws[i] = new
    return Ws


def reference_transfer(V_body, F_body, W_body, V_garment, F_garment, *,
                       distance_ratio=DISTANCE_RATIO, max_angle=ANGLE_DEGREES,
                       smooth_steps=SMOOTH_STEPS, smooth_alpha=SMOOTH_ALPHA):
    """The whole plain method: match, inpaint, smooth.

    Parameters
    ----------
    V_body : (nb, 3) float array
    F_body : (mb, 3) int array
    W_body : (nb, J) float array or scipy sparse
    V_garment : (n, 3) float array
    F_garment : (m, 3) int array
    distance_ratio, max_angle, smooth_steps, smooth_alpha
        The sample's parameters (defaults: 0.05, 30, 10, 0.2).

    Returns
    -------
    W : (n, J) float array
        Final weights (no influence limiting, no renormalisation).
    matched : (n,) bool array
        Rows copied from the body.
    """
    D = reference_distance(V_garment, distance_ratio)
    matched, W_closest = reference_match(V_body, F_body, W_body, V_garment, F_garment, D, max_angle)
    W = reference_inpaint(V_garment, F_garment, W_closest, matched)
    if smooth_steps > 0:
        adjacency = igl.adjacency_list(np.ascontiguousarray(F_garment, dtype=np.int64))
        region = reference_smoothing_region(V_garment, F_garment, matched, D, adjacency)
        W = reference_smooth(F_garment, W, region, smooth_steps, smooth_alpha, adjacency)
    return W, matched


__all__ = [
    "reference_transfer", "reference_match", "reference_match_test",
    "reference_closest_point", "reference_inpaint", "reference_quadratic",
    "reference_smoothing_region", "reference_smooth", "reference_distance",
    "interpolate_barycentric",
]
