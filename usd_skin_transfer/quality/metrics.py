"""Quality metrics for transferred weights, on numpy arrays.

Metrics (all computed by deforming with linear blend skinning in test poses):

* **stretch** — ``|log(posed edge length / rest length)|`` over every garment
  edge, pooled over poses; p99 says "how stretched", p99.9 says "tearing";
* **follow** — for garment points near the body, how much their distance to
  the body surface point they sat on changes when posed (p95, relative to the
  garment's size): a rigidly weighted garment stretches nothing but leaves
  the body;
* **weight error** — half the L1 distance to the author's weights, per vertex.

:func:`facing_the_body` tells the near points that face the body from those that face
away from it, across a gap, toward another body part (a sleeve's underside over the
torso): following that part is what tears a garment, so a follow over only the points
that face the body tells such misses apart.

Per-garment bundles of them (with the baselines and ``--truth`` weights) are
built in :mod:`usd_skin_transfer.quality.evaluation`.
"""

import numpy as np
import scipy.sparse as sp

from ..core.geometry import mesh_edges
from ..core.matching import face_normals, vertex_normals
from .reference_matching import interpolate_barycentric, reference_closest_point

#: Fraction of the garment's bbox diagonal used as matching distance D.
DISTANCE_RATIO = 0.05
#: Largest angle between a garment point's normal and the body's beneath it for it to face the body (the paper's θ).
FACING_ANGLE = 30.0
#: Truth rows putting at least this much on joints the body never uses are unreliable.
UNRELIABLE_MASS = 0.05
#: Rows posed at once with dense weights: each holds every joint's transform of the point (J × 3 floats).
_LBS_BLOCK_ROWS = 32_768


def _homogeneous(points):
    """(n,3) -> (n,4) with a trailing column of ones."""
    P = np.asarray(points, dtype=np.float64)
    return np.hstack([P, np.ones((len(P), 1))])


def lbs(points, weights, skinning_transforms):
    """Linear blend skinning with row vectors, as UsdSkel does it (no renormalising).

    Parameters
    ----------
    points : (n, 3) float array
        Rest points in skeleton space.
    weights : (n, J) float array or scipy sparse matrix
        Skin weights in skeleton joint order.
    skinning_transforms : (J, 4, 4) float array
        ``inv(bind_j) · posed_j`` per joint, row-vector convention.

    Returns
    -------
    (n, 3) float64 array
        ``p'_i = Σ_j w_ij · ([p_i, 1] · X_j)[:3]``.
    """
    X = np.asarray(skinning_transforms, dtype=np.float64)[:, :, :3]
    Ph = _homogeneous(points)
    if not sp.issparse(weights):  # every point under every joint: one matrix product per block of rows
        W, every_joint = np.asarray(weights, dtype=np.float64), X.transpose(1, 0, 2).reshape(4, -1)
        out = np.empty((len(Ph), 3))
        for start in range(0, len(Ph), _LBS_BLOCK_ROWS):
            block = slice(start, start + _LBS_BLOCK_ROWS)
            moved = (Ph[block] @ every_joint).reshape(-1, len(X), 3)
            out[block] = np.einsum("nj,njk->nk", W[block], moved)
        return out
    W = sp.csr_matrix(weights)
    rows = np.repeat(np.arange(W.shape[0]), np.diff(W.indptr))
    moved = np.einsum("ni,nik->nk", Ph[rows], X[W.indices])  # each point under each of its joints
    # Each point's weighted sum as one sparse product (np.add.at is several times slower).
    blend = sp.csr_matrix((W.data, np.arange(W.nnz), W.indptr), shape=(W.shape[0], W.nnz))
    return blend @ moved


def stretch(points, faces, weights, poses):
    """Edge stretch of a skinned mesh over a set of poses.

    Parameters
    ----------
    points : (n, 3) float array
    faces : (m, 3) int array
    weights : (n, J) float array or scipy sparse
    poses : sequence of Pose
        Objects with ``skinning_transforms`` (J, 4, 4).

    Returns
    -------
    dict
        ``p99``, ``p999`` (floats, pooled over all poses and edges),
        ``per_edge`` (E,) maximum over poses, ``per_pose`` (P, E),
        ``edges`` (E, 2), ``face_edges`` (m, 3); degenerate rest edges score 0.
        Percentiles are NaN when the weights produce NaN points and inf when
        an edge collapses to zero length.
    """
    edges, face_edges = mesh_edges(faces)
    P = np.asarray(points, dtype=np.float64)
    rest = np.linalg.norm(P[edges[:, 0]] - P[edges[:, 1]], axis=1)
    ok = rest > 1e-9 * max(np.ptp(P, axis=0).max(), 1e-300)
    per_pose = np.zeros((len(poses), len(edges)))
    for k, pose in enumerate(poses):
        Q = lbs(P, weights, pose.skinning_transforms)
        posed = np.linalg.norm(Q[edges[:, 0]] - Q[edges[:, 1]], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            per_pose[k, ok] = np.abs(np.log(posed[ok] / rest[ok]))
    pooled = per_pose[:, ok].ravel()
    p99, p999 = _percentiles(pooled, (99.0, 99.9))
    return {"p99": p99, "p999": p999, "per_edge": per_pose.max(axis=0) if len(poses) else
            np.zeros(len(edges)), "per_pose": per_pose, "edges": edges, "face_edges": face_edges}


def _percentiles(values, qs):
    """Percentiles of ``values``; all NaN if any is NaN or there are none, all inf if any is inf."""
    if len(values) == 0 or np.isnan(values).any():
        return tuple(float("nan") for _ in qs)
    if np.isinf(values).any():
        return tuple(float("inf") for _ in qs)
    return tuple(float(v) for v in np.percentile(values, qs))


def follow(garment_points, garment_weights, body_points, body_faces, body_weights, poses, D, among=None):
    """How well garment points near the body keep their distance to it when posed.

    Parameters
    ----------
    garment_points : (n, 3) float array
    garment_weights : (n, J) float array or scipy sparse
    body_points : (nb, 3) float array
    body_faces : (mb, 3) int array
    body_weights : (nb, J) float array or scipy sparse
    poses : sequence of Pose
    D : float
        Matching distance; points within ``D / 2`` of the body at rest count.
    among : (n,) bool array, optional
        Only these points can count (e.g. :func:`facing_the_body`).

    Returns
    -------
    float
        95th percentile (over near points and poses) of ``| |g' − b'| − |g − b| |``
        divided by the garment's largest bounding-box side, where ``b`` is the
        closest body surface point at rest and ``b'`` the same triangle and
        barycentrics on the posed body.  NaN when no point is near or values
        are non-finite.
    """
    (value,) = follows(garment_points, garment_weights, body_points, body_faces, body_weights, poses, D, (among,))
    return value


def follows(garment_points, garment_weights, body_points, body_faces, body_weights, poses, D, subsets,
            closest=None):
    """:func:`follow` over several sets of points, posing the garment and the body once.

    Parameters
    ----------
    garment_points, garment_weights, body_points, body_faces, body_weights, poses, D
        As for :func:`follow`.
    subsets : sequence of (n,) bool arrays or None
        Each limits the near points as ``among`` does; None keeps them all.
    closest : tuple, optional
        The garment points' closest body points, as
        :func:`.reference_matching.reference_closest_point` gives them (found here
        when not given): every method scored on one garment shares them.

    Returns
    -------
    tuple of float
        One :func:`follow` figure per subset.
    """
    G = np.asarray(garment_points, dtype=np.float64)
    F = np.asarray(body_faces, dtype=np.int64)
    sqrD, tri, bary = reference_closest_point(body_points, F, G) if closest is None else closest
    dist = np.sqrt(np.maximum(sqrD, 0.0))
    near = dist <= 0.5 * D
    kept = [near if among is None else near & np.asarray(among, dtype=bool) for among in subsets]
    scored = np.any(kept, axis=0) if kept else np.zeros_like(near)
    if not scored.any() or not poses:
        return tuple(float("nan") for _ in kept)
    Wg = garment_weights[scored] if sp.issparse(garment_weights) else np.asarray(garment_weights)[scored]
    tri, bary, rest = tri[scored], bary[scored], dist[scored]
    # Only the corners of the triangles beneath the scored points are posed, not the whole body.
    corners, local = np.unique(F[tri], return_inverse=True)
    local = local.reshape(len(tri), 3)
    Vb = np.asarray(body_points, dtype=np.float64)[corners]
    Wb = body_weights[corners] if sp.issparse(body_weights) else np.asarray(body_weights)[corners]
    changes = np.empty((len(poses), int(scored.sum())))
    for k, pose in enumerate(poses):
        g = lbs(G[scored], Wg, pose.skinning_transforms)
        b = interpolate_barycentric(lbs(Vb, Wb, pose.skinning_transforms), bary, np.arange(len(tri)), local)
        changes[k] = np.abs(np.linalg.norm(g - b, axis=1) - rest)
    size = float(np.ptp(G, axis=0).max())
    out = []
    for mask in kept:
        columns = mask[scored]
        (p95,) = _percentiles(changes[:, columns].ravel(), (95.0,)) if columns.any() else (float("nan"),)
        out.append(p95 / size)
    return tuple(out)


def facing_the_body(garment_points, garment_faces, body_points, body_faces, max_angle=FACING_ANGLE, closest=None):
    """Garment points whose normal is within ``max_angle`` of the body's at their closest point.

    Parameters
    ----------
    garment_points : (n, 3) float array
    garment_faces : (m, 3) int array
    body_points : (nb, 3) float array
    body_faces : (mb, 3) int array
    max_angle : float
        Degrees.
    closest : tuple, optional
        As for :func:`follows`.

    Returns
    -------
    (n,) bool array
        False also where a normal is undefined (a point in no face).
    """
    G = np.asarray(garment_points, dtype=np.float64)
    Vb, Fb = np.asarray(body_points, dtype=np.float64), np.asarray(body_faces, dtype=np.int64)
    _, tri, _ = reference_closest_point(Vb, Fb, G) if closest is None else closest
    body_normals = face_normals(Vb, Fb)
    body_normals /= np.maximum(np.linalg.norm(body_normals, axis=1, keepdims=True), 1e-300)
    cosine = np.einsum("ij,ij->i", vertex_normals(G, np.asarray(garment_faces, dtype=np.int64)), body_normals[tri])
    return cosine >= np.cos(np.radians(max_angle))


def unused_joints(body_weights):
    """Joints that carry no weight anywhere on the body.

    Parameters
    ----------
    body_weights : (nb, J) float array or scipy sparse

    Returns
    -------
    (J,) bool array
    """
    totals = np.asarray(abs(body_weights).sum(axis=0)).ravel()
    return totals <= 0.0


def weight_error(W, W_truth, unused_joints_mask=None):
    """Per-vertex half-L1 distance to the author's weights.

    Parameters
    ----------
    W : (n, J) float array or scipy sparse
        Weights to judge.
    W_truth : (n, J) float array or scipy sparse
        The author's weights, same joint order.
    unused_joints_mask : (J,) bool array, optional
        Joints the body never uses (see :func:`unused_joints`).

    Returns
    -------
    dict
        ``mean_l1_half`` (0 = identical, 1 = disjoint) over all points and
        ``mean_l1_half_reliable`` over points whose truth puts less than 5 %
        on unused joints (NaN when there are none); ``per_vertex`` (n,).
    """
    A = W.toarray() if sp.issparse(W) else np.asarray(W, dtype=np.float64)
    T = W_truth.toarray() if sp.issparse(W_truth) else np.asarray(W_truth, dtype=np.float64)
    per_vertex = 0.5 * np.abs(A - T).sum(axis=1)
    reliable = np.ones(len(T), dtype=bool)
    if unused_joints_mask is not None:
        reliable = T[:, np.asarray(unused_joints_mask, dtype=bool)].sum(axis=1) < UNRELIABLE_MASS
    mean_reliable = float(per_vertex[reliable].mean()) if reliable.any() else float("nan")
    return {"mean_l1_half": float(per_vertex.mean()) if len(T) else float("nan"),
            "mean_l1_half_reliable": mean_reliable, "per_vertex": per_vertex}


def matching_distance(garment_points, ratio=DISTANCE_RATIO):
    """Matching distance D = ``ratio`` × the garment's bounding-box diagonal.

    Parameters
    ----------
    garment_points : (n, 3) float array
    ratio : float

    Returns
    -------
    float
    """
    G = np.asarray(garment_points, dtype=np.float64)
    return ratio * float(np.linalg.norm(np.ptp(G, axis=0)))


__all__ = ["facing_the_body", "follow", "follows", "lbs", "matching_distance", "stretch", "unused_joints",
           "weight_error"]
