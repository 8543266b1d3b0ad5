"""The matching stage of the plain method, as the authors' Python sample does it.

Closest point on the body (``igl.point_mesh_squared_distance``), barycentric
interpolation of weights and vertex normals, and the sample's acceptance test
(``sqrD <= D**2`` and ``degrees(arccos(dot(n1, n2))) <= max_angle``, no
clipping, so a NaN angle means "unmatched"); see :mod:`usd_skin_transfer.quality.reference`
for the whole method.  The closest point and the interpolation are also what
:mod:`usd_skin_transfer.quality.baselines` and :mod:`usd_skin_transfer.quality.evaluation` use.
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


def as_dense(W):
    """Return weights as a C-contiguous float64 array (densifies scipy sparse)."""
    if sp.issparse(W):
        W = W.toarray()
    return np.ascontiguousarray(W, dtype=np.float64)


def as_mesh(V, F):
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
    V_body, F_body = as_mesh(V_body, F_body)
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
    V_body, F_body = as_mesh(V_body, F_body)
    V_garment, F_garment = as_mesh(V_garment, F_garment)
    W_body = as_dense(W_body)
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


__all__ = [
    "interpolate_barycentric", "reference_closest_point", "reference_distance",
    "reference_match", "reference_match_test",
]
