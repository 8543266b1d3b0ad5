"""Quality metrics for transferred weights.

Metrics (all computed by deforming with linear blend skinning in test poses):

* **stretch** — ``|log(posed edge length / rest length)|`` over every garment
  edge, pooled over poses; p99 says "how stretched", p99.9 says "tearing";
* **follow** — for garment points near the body, how much their distance to
  the body surface point they sat on changes when posed (p95, relative to the
  garment's size): a rigidly weighted garment stretches nothing but leaves
  the body;
* **weight error** — half the L1 distance to the author's weights, per vertex.

The baselines they are compared with live in :mod:`usd_skin_transfer.baselines`.
"""

import logging

import numpy as np
import scipy.sparse as sp

from . import baselines
from .geometry import mesh_edges
from .reference import interpolate_barycentric, reference_closest_point

log = logging.getLogger(__name__)

#: Fraction of the garment's bbox diagonal used as matching distance D.
DISTANCE_RATIO = 0.05
#: Truth rows putting at least this much on joints the body never uses are unreliable.
UNRELIABLE_MASS = 0.05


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
    W = sp.coo_matrix(weights)
    X = np.asarray(skinning_transforms, dtype=np.float64)
    rows, cols, vals = W.row, W.col, W.data
    Ph = _homogeneous(points)
    moved = np.einsum("ni,nik->nk", Ph[rows], X[cols][:, :, :3])
    out = np.zeros((len(Ph), 3))
    np.add.at(out, rows, vals[:, None] * moved)
    return out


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


def follow(garment_points, garment_weights, body_points, body_faces, body_weights, poses, D):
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

    Returns
    -------
    float
        95th percentile (over near points and poses) of ``| |g' − b'| − |g − b| |``
        divided by the garment's largest bounding-box side, where ``b`` is the
        closest body surface point at rest and ``b'`` the same triangle and
        barycentrics on the posed body.  NaN when no point is near or values
        are non-finite.
    """
    G = np.asarray(garment_points, dtype=np.float64)
    F = np.asarray(body_faces, dtype=np.int64)
    sqrD, tri, bary = reference_closest_point(body_points, F, G)
    dist = np.sqrt(np.maximum(sqrD, 0.0))
    near = dist <= 0.5 * D
    if not near.any() or not poses:
        return float("nan")
    Wg = garment_weights[near] if sp.issparse(garment_weights) else np.asarray(garment_weights)[near]
    tri, bary, rest = tri[near], bary[near], dist[near]
    changes = []
    for pose in poses:
        g = lbs(G[near], Wg, pose.skinning_transforms)
        body = lbs(body_points, body_weights, pose.skinning_transforms)
        b = interpolate_barycentric(body, bary, tri, F)
        changes.append(np.abs(np.linalg.norm(g - b, axis=1) - rest))
    (p95,) = _percentiles(np.concatenate(changes), (95.0,))
    return p95 / float(np.ptp(G, axis=0).max())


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


def garment_quality(garment_points=None, garment_faces=None, weights=None, body_points=None,
                    body_faces=None, body_weights=None, poses=None, truth=None, D=None, *,
                    skeleton=None, body=None, garment=None, result=None, settings=None):
    """All metrics of one garment's weights.

    Two call forms: numpy arrays (below), or the pipeline's keyword form
    ``garment_quality(skeleton=SkeletonInfo, body=BodyArrays,
    garment=GarmentArrays, result=TransferResult, settings=TransferSettings)``,
    which builds the test poses itself and returns only JSON-ready numbers
    (see :func:`pipeline_quality`).

    Parameters
    ----------
    garment_points : (n, 3) float array
    garment_faces : (m, 3) int array
    weights : (n, J) float array or scipy sparse, or None
        None (a failed method) gives NaN everywhere.
    body_points : (nb, 3) float array
    body_faces : (mb, 3) int array
    body_weights : (nb, J) float array or scipy sparse
    poses : sequence of Pose
    truth : (n, J) float array, optional
        The author's weights.
    D : float, optional
        Matching distance; default :func:`matching_distance`.

    Returns
    -------
    dict
        ``stretch_p99``, ``stretch_p999``, ``follow``, ``error``,
        ``error_reliable`` (floats, NaN when unavailable) and ``stretch``
        (the full :func:`stretch` dict, or None).
    """
    if result is not None:
        return pipeline_quality(skeleton, body, garment, result, settings, truth)
    nan = float("nan")
    out = {"stretch_p99": nan, "stretch_p999": nan, "follow": nan, "error": nan,
           "error_reliable": nan, "stretch": None}
    if weights is None:
        return out
    D = matching_distance(garment_points) if D is None else D
    s = stretch(garment_points, garment_faces, weights, poses)
    out.update(stretch_p99=s["p99"], stretch_p999=s["p999"], stretch=s,
               follow=follow(garment_points, weights, body_points, body_faces, body_weights, poses, D))
    if truth is not None:
        e = weight_error(weights, truth, unused_joints(body_weights))
        out.update(error=e["mean_l1_half"], error_reliable=e["mean_l1_half_reliable"])
    return out


def load_truth(path, joints):
    """Reference weights per prim from an ``.npz`` (the format of the shared cases' ``truth.npz``).

    Parameters
    ----------
    path : str or os.PathLike
        Holds ``joints`` (J',) joint paths naming its columns and one (n, J') array per
        prim path.
    joints : sequence of str
        The skeleton's joint order to map the columns to.

    Returns
    -------
    dict
        prim path -> (n, J) float64 array in ``joints`` order.
    """
    from .errors import InputError

    try:
        data = np.load(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read reference weights ({exc})") from exc
    names = [str(j) for j in data["joints"]]
    column = {name: k for k, name in enumerate(joints)}
    missing = [name for name in names if name not in column]
    if missing:
        raise InputError(f"{path}: joints not in the skeleton: {missing[:5]}")
    out = {}
    for key in data.files:
        if key.startswith("/"):
            W = np.zeros((len(data[key]), len(joints)))
            W[:, [column[name] for name in names]] = data[key]
            out[key] = W
    return out


def pipeline_quality(skeleton, body, garment, result, settings=None, truth=None):
    """Quality of a pipeline transfer, with both baselines for scale.

    Parameters
    ----------
    skeleton : SkeletonInfo-like
        ``joints`` (J,), ``parents`` (J,), ``bind_transforms`` (J, 4, 4).
    body : BodyArrays-like
        ``points`` (nb, 3), ``triangles`` (mb, 3), ``weights`` (nb, J).
    garment : GarmentArrays-like
        ``points`` (n, 3) in skeleton space, ``triangles`` (m, 3).
    result : TransferResult-like
        ``weights`` (n, J).
    settings : TransferSettings-like, optional
        ``max_distance_ratio`` sets D (default 0.05).
    truth : (n, J) float array, optional
        Reference weights; adds ``error`` and ``error_reliable`` to every entry.

    Returns
    -------
    dict
        ``poses`` (names), ``stretch_p99``, ``stretch_p999``, ``follow``,
        ``closest_point`` and ``plain`` (the same three for each baseline; the
        plain paper method gives ``{"failure": why}`` where it cannot run);
        floats, NaN/inf as ``None`` so the dict is JSON-ready.
    """
    from .poses import test_poses

    poses = test_poses(skeleton.joints, skeleton.parents, skeleton.bind_transforms)
    ratio = getattr(settings, "max_distance_ratio", DISTANCE_RATIO)
    D = matching_distance(garment.points, ratio)
    keys = ("stretch_p99", "stretch_p999", "follow")
    if truth is not None:
        if truth.shape[0] != len(garment.points):
            from .errors import InputError, prim_message

            raise InputError(prim_message(garment.path, f"reference weights have {truth.shape[0]} rows "
                                                        f"for {len(garment.points)} points"))
        keys += ("error", "error_reliable")

    def numbers(W):
        q = garment_quality(garment.points, garment.triangles, W, body.points, body.triangles,
                            body.weights, poses, D=D, truth=truth)
        return {k: (q[k] if q.get(k) is not None and np.isfinite(q[k]) else None) for k in keys}

    out = {"poses": [p.name for p in poses]}
    if not poses:
        return out
    out.update(numbers(result.weights))
    out["closest_point"] = numbers(baselines.closest_point_weights(
        garment.points, body.points, body.triangles, body.weights))
    plain, info = baselines.plain_method_weights(garment.points, garment.triangles, body.points,
                                                 body.triangles, body.weights)
    out["plain"] = numbers(plain) if plain is not None else {"failure": info["failure"]}
    return out


__all__ = ["lbs", "stretch", "follow", "unused_joints", "weight_error",
           "matching_distance", "garment_quality", "pipeline_quality", "load_truth"]
