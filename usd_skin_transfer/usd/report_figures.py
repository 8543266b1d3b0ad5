"""The figures a garment's report carries: its quality metrics and its picture.

Both are asked for (``--quality``, ``--report-dir``) and cost imports a plain run never
pays: the metrics' test poses and baselines, and matplotlib for the picture, which is
optional (without it the picture is skipped with a warning, never an error).
"""

import logging
import os

from ..quality.report import selection_label

log = logging.getLogger(__name__)


def quality_hook(*, skeleton, body, garment, result, settings, truth=None):
    """Quality metrics for one garment (``GarmentReport.quality``).

    Calls ``evaluation.garment_quality(skeleton=SkeletonInfo, body=BodyArrays,
    garment=GarmentArrays, result=TransferResult, settings=TransferSettings) -> dict``.
    """
    from ..quality import evaluation  # only --quality pays for the metrics' imports

    return evaluation.garment_quality(skeleton=skeleton, body=body, garment=garment,
                                      result=result, settings=settings, truth=truth)


def picture_name(path, selection=()):
    """File name of a garment's picture: its path, then its variants (``Top.outfit-formal.png``)."""
    name = path.strip("/").replace("/", "_")
    for choice in selection:
        name += f".{choice['set']}-{choice['variant']}"
    return name + ".png"


def earlier_picture(report_dir, path, selection):
    """The picture an earlier run drew of an up-to-date garment, if it is still there."""
    name = picture_name(path, selection)
    if report_dir and os.path.isfile(os.path.join(os.fspath(report_dir), name)):
        return name
    return None


def picture_hook(report_dir, *, skeleton, body, garment, result, selection=()):
    """PNG of one garment's transfer in ``report_dir``; skipped (logged) without matplotlib.

    Seen from the front, upright in the stage's up axis (``skeleton.up``).
    ``selection``: the garment's variants (report form), in the file name and title.
    """
    try:
        from ..quality import baselines, body_axes, pictures, poses, skeleton_roles
        test_poses = poses.test_poses(skeleton.joints, skeleton.parents, skeleton.bind_transforms,
                                      skeleton.up)
        if not test_poses:
            return None
        closest = baselines.closest_point_weights(garment.points, body.points, body.triangles,
                                                  body.weights)
        roles = skeleton_roles.find_roles(skeleton.joints, skeleton.parents)
        frame = body_axes.view_frame(skeleton.bind_transforms[:, 3, :3], roles, skeleton.up)
        title = f"{garment.path} {selection_label(selection)}".strip()
        return pictures.transfer_picture(
            os.path.join(os.fspath(report_dir), picture_name(garment.path, selection)), title,
            garment.points, garment.triangles, (result.matched, result.inpainted, result.fallback),
            closest, result.weights_csr, test_poses, (frame.left, frame.up, frame.front))
    except ImportError as exc:
        log.warning("no pictures in the report directory: %s", exc)
    return None
