"""PNG pictures of a garment's transfer for ``--report-dir`` (needs matplotlib).

One picture per garment, three panels side by side, all seen from the front
(orthographic, faces painted back to front):

1. the rest shape coloured by how each vertex got its weights — matched
   (copied from the body) blue, inpainted white, island fallback orange;
2. closest-point weights in the worst test pose, faces coloured by stretch;
3. our weights in the same pose, same colour scale.

matplotlib is optional (``pip install usd_skin_transfer[report]``); it is
imported only when a picture is drawn, and only through its object API with
the Agg canvas, so no global backend is changed.
"""

import logging
from pathlib import Path

import numpy as np

from .metrics import stretch

log = logging.getLogger(__name__)

MATCHED_RGBA = (0.20, 0.40, 0.85, 1.0)
INPAINTED_RGBA = (1.0, 1.0, 1.0, 1.0)
FALLBACK_RGBA = (1.0, 0.55, 0.10, 1.0)
#: Stretch (|log length ratio|) shown at the top of the colour scale.
STRETCH_VMAX = 0.5


def _matplotlib():
    """Import the matplotlib pieces used here, or raise a helpful ImportError."""
    try:
        from matplotlib import cm, colormaps, colors
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import PolyCollection
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("usd_skin_transfer pictures need matplotlib: "
                          "pip install usd_skin_transfer[report]") from exc
    return cm, colormaps, colors, FigureCanvasAgg, PolyCollection, Figure


def project(points, left=(1.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), front=(0.0, 0.0, 1.0)):
    """Front view coordinates of points.

    Parameters
    ----------
    points : (n, 3) float array
    left, up, front : (3,) float arrays
        The body's axes; the character's left appears on the picture's right.

    Returns
    -------
    xy : (n, 2) float64 array
        Screen coordinates.
    depth : (n,) float64 array
        Distance towards the viewer.
    """
    P = np.asarray(points, dtype=np.float64)
    return np.stack([P @ np.asarray(left), P @ np.asarray(up)], axis=1), P @ np.asarray(front)


def status_face_colors(faces, matched, inpainted, fallback):
    """RGBA per face from per-vertex status; fallback beats inpainted beats matched.

    Parameters
    ----------
    faces : (m, 3) int array
    matched, inpainted, fallback : (n,) bool arrays
        ``matched`` is the default colour; it is accepted for symmetry.

    Returns
    -------
    (m, 4) float64 array
    """
    F = np.asarray(faces, dtype=np.int64)
    out = np.tile(MATCHED_RGBA, (len(F), 1))
    out[np.asarray(inpainted)[F].any(axis=1)] = INPAINTED_RGBA
    out[np.asarray(fallback)[F].any(axis=1)] = FALLBACK_RGBA
    return out


def face_stretch(stretch_result, pose_index):
    """Largest edge stretch of each face in one pose.

    Parameters
    ----------
    stretch_result : dict
        Output of :func:`usd_skin_transfer.quality.metrics.stretch`.
    pose_index : int

    Returns
    -------
    (m,) float64 array
    """
    return stretch_result["per_pose"][pose_index][stretch_result["face_edges"]].max(axis=1)


def worst_pose(stretch_results):
    """Index of the pose with the highest per-pose p99 stretch over several methods.

    Parameters
    ----------
    stretch_results : sequence of dict
        :func:`usd_skin_transfer.quality.metrics.stretch` outputs for the same poses.

    Returns
    -------
    int
    """
    scores = np.max([np.nan_to_num(np.percentile(s["per_pose"], 99, axis=1), nan=np.inf)
                     for s in stretch_results], axis=0)
    return int(np.argmax(scores))


def _draw_mesh(ax, poly_cls, points, faces, face_rgba, axes):
    """Paint faces back to front on a 2D axis."""
    xy, depth = project(points, *axes)
    F = np.asarray(faces, dtype=np.int64)
    order = np.argsort(depth[F].mean(axis=1))
    ax.add_collection(poly_cls(xy[F[order]], facecolors=face_rgba[order],
                               edgecolors=(0, 0, 0, 0.15), linewidths=0.1))
    ax.set_xlim(xy[:, 0].min(), xy[:, 0].max())
    ax.set_ylim(xy[:, 1].min(), xy[:, 1].max())
    ax.set_aspect("equal")
    ax.set_facecolor((0.85, 0.85, 0.85))
    ax.set_xticks([])
    ax.set_yticks([])


def garment_picture(path, title, points, faces, status, panels, axes=None):
    """Write one garment's PNG: status panel plus stretch panels.

    Parameters
    ----------
    path : path-like
        Output PNG file (parent folders are created).
    title : str
        Figure title, e.g. the garment's prim path.
    points : (n, 3) float array
        Rest points.
    faces : (m, 3) int array
    status : tuple of three (n,) bool arrays
        ``(matched, inpainted, fallback)``.
    panels : sequence of (str, (n, 3) float array, (m,) float array)
        Label, posed points and per-face stretch of each method.
    axes : tuple of three (3,) arrays, optional
        The body's ``(left, up, front)``; default +X, +Y, +Z.

    Returns
    -------
    Path
        ``path``.
    """
    cm, colormaps, colors, canvas_cls, poly_cls, figure_cls = _matplotlib()
    axes = axes or ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    fig = figure_cls(figsize=(4.0 * (1 + len(panels)), 5.0), dpi=100)
    canvas_cls(fig)
    ax = fig.add_subplot(1, 1 + len(panels), 1)
    _draw_mesh(ax, poly_cls, points, faces, status_face_colors(faces, *status), axes)
    ax.set_title("matched blue / inpainted white / fallback orange", fontsize=8)
    norm = colors.Normalize(0.0, STRETCH_VMAX)
    cmap = colormaps["magma_r"]
    for k, (label, posed, values) in enumerate(panels):
        ax = fig.add_subplot(1, 1 + len(panels), k + 2)
        rgba = cmap(norm(np.nan_to_num(values, nan=STRETCH_VMAX, posinf=STRETCH_VMAX)))
        _draw_mesh(ax, poly_cls, posed, faces, rgba, axes)
        ax.set_title(label, fontsize=9)
    fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), ax=fig.axes[1:] or fig.axes,
                 label="stretch |log(l / l0)|", shrink=0.7)
    fig.suptitle(title, fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    log.info("wrote %s", path)
    return path


def transfer_picture(path, title, points, faces, status, closest_weights, our_weights, poses,
                     axes=None):
    """Picture comparing closest-point and our weights in the worst test pose.

    Parameters
    ----------
    path : path-like
    title : str
    points : (n, 3) float array
    faces : (m, 3) int array
    status : tuple of three (n,) bool arrays
        ``(matched, inpainted, fallback)`` of our transfer.
    closest_weights, our_weights : (n, J) float array or scipy sparse
    poses : sequence of Pose
        Non-empty.
    axes : tuple of three (3,) arrays, optional
        The body's ``(left, up, front)``.

    Returns
    -------
    Path
    """
    from .metrics import lbs

    methods = (("closest point", closest_weights), ("ours", our_weights))
    results = [stretch(points, faces, W, poses) for _, W in methods]
    k = worst_pose(results)
    panels = [(f"{label} — {poses[k].name}", lbs(points, W, poses[k].skinning_transforms),
               face_stretch(s, k)) for (label, W), s in zip(methods, results)]
    return garment_picture(path, title, points, faces, status, panels, axes)


__all__ = [
    "face_stretch", "garment_picture", "project", "status_face_colors", "transfer_picture",
    "worst_pose",
]
