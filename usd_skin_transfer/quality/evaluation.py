"""Per-garment quality: every metric of one garment's weights, with baselines and truth.

:func:`garment_quality` bundles the metrics of :mod:`usd_skin_transfer.quality.metrics`
(stretch, follow, weight error) for one set of weights; :func:`pipeline_quality`
runs it on a pipeline transfer and on both baselines of
:mod:`usd_skin_transfer.quality.baselines`; :func:`load_truth` reads ``--truth`` weights.
"""

import logging

import numpy as np

from . import baselines
from .metrics import (
    DISTANCE_RATIO,
    follows,
    matching_distance,
    stretch,
    unused_joints,
    weight_error,
)
from .reference_matching import reference_closest_point

log = logging.getLogger(__name__)


def garment_quality(garment_points=None, garment_faces=None, weights=None, body_points=None,
                    body_faces=None, body_weights=None, poses=None, truth=None, D=None, facing=None,
                    closest=None, *, skeleton=None, body=None, garment=None, result=None, settings=None):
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
    facing : (n,) bool array, optional
        The points that face the body (:func:`.metrics.facing_the_body`); adds
        ``follow_facing``, the follow over only those.
    closest : tuple, optional
        The garment points' closest body points (:func:`.metrics.follows`), shared by
        every method scored on the garment.

    Returns
    -------
    dict
        ``stretch_p99``, ``stretch_p999``, ``follow``, ``follow_facing`` (NaN without
        ``facing``), ``error``, ``error_reliable`` (floats, NaN when unavailable) and ``stretch``
        (the full :func:`stretch` dict, or None).
    """
    if result is not None:
        return pipeline_quality(skeleton, body, garment, result, settings, truth)
    nan = float("nan")
    out = {"stretch_p99": nan, "stretch_p999": nan, "follow": nan, "follow_facing": nan, "error": nan,
           "error_reliable": nan, "stretch": None}
    if weights is None:
        return out
    D = matching_distance(garment_points) if D is None else D
    s = stretch(garment_points, garment_faces, weights, poses)
    subsets = (None,) if facing is None else (None, facing)
    figures = follows(garment_points, weights, body_points, body_faces, body_weights, poses, D, subsets, closest)
    out.update(stretch_p99=s["p99"], stretch_p999=s["p999"], stretch=s, follow=figures[0])
    if facing is not None:
        out["follow_facing"] = figures[1]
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
    from ..errors import InputError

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


def _why_missing(key, value):
    """Why figure ``key`` has no finite value (``value`` NaN, inf or None)."""
    if key.startswith("stretch"):
        return ("an edge collapses to zero length in a pose" if value is not None and np.isinf(value)
                else "the weights give points that are not finite")
    if key == "follow":
        return "no garment point lies within D/2 of the body at rest, so nothing can follow it"
    return "the reference weights give no finite error"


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
        ``closest_point``, ``plain`` and ``anchored`` (the same three for each
        baseline, each cut to the transfer's influences per point; a plain method
        that cannot run gives ``{"failure": why}``);
        floats, NaN/inf as ``None`` so the dict is JSON-ready. Nothing is left
        unexplained: ``missing_roles`` names the roles no joint name gives (the
        poses they cost are not scored), ``unscored`` says why there are no
        figures at all, ``why_missing`` says why a figure is ``None``.
    """
    from .poses import missing_roles, missing_roles_message, test_poses

    poses = test_poses(skeleton.joints, skeleton.parents, skeleton.bind_transforms,
                       getattr(skeleton, "up", None))
    ratio = getattr(settings, "max_distance_ratio", DISTANCE_RATIO)
    D = matching_distance(garment.points, ratio)
    keys = ("stretch_p99", "stretch_p999", "follow")
    if truth is not None:
        if truth.shape[0] != len(garment.points):
            from ..errors import InputError, prim_message

            raise InputError(prim_message(garment.path, f"reference weights have {truth.shape[0]} rows "
                                                        f"for {len(garment.points)} points"))
        keys += ("error", "error_reliable")

    out = {"poses": [p.name for p in poses]}
    missing = missing_roles(skeleton.joints, skeleton.parents)[0]
    if missing:
        out["missing_roles"] = missing
    if not poses:
        out["unscored"] = (missing_roles_message(skeleton.joints, skeleton.parents)
                           or "no test pose can be built for this skeleton")
        return out
    closest = reference_closest_point(body.points, body.triangles, garment.points)  # one query for every method

    def numbers(W):
        q = garment_quality(garment.points, garment.triangles, W, body.points, body.triangles,
                            body.weights, poses, D=D, truth=truth, closest=closest)
        out = {k: (q[k] if q.get(k) is not None and np.isfinite(q[k]) else None) for k in keys}
        why = {k: _why_missing(k, q.get(k)) for k in keys if out[k] is None}
        return dict(out, why_missing=why) if why else out

    out.update(numbers(result.weights))
    K = getattr(result, "max_influences", 0)
    out["closest_point"] = numbers(baselines.top_influences(baselines.closest_point_weights(
        garment.points, body.points, body.triangles, body.weights, closest), K))
    for key, method in (("plain", baselines.plain_method_weights), ("anchored", baselines.anchored_plain_weights)):
        W, info = method(garment.points, garment.triangles, body.points, body.triangles, body.weights)
        out[key] = numbers(baselines.top_influences(W, K)) if W is not None else {"failure": info["failure"]}
    return out


__all__ = ["garment_quality", "load_truth", "pipeline_quality"]

