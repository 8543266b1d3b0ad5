"""PNG pictures of a garment's transfer for ``--report-dir`` (needs matplotlib).

One picture per garment, three panels side by side (orthographic, faces painted
back to front):

1. the rest shape seen from the front, upright in the body's own axes (the
   stage's up axis; :func:`.body_axes.view_frame`), coloured by how each vertex
   got its weights: matched (copied from the body) blue, inpainted white,
   island fallback orange;
2. closest-point weights in the worst test pose, faces coloured by stretch;
3. our weights in the same pose, same colour scale, same view.

The worst pose is drawn from the side of the body that shows its stretch
(:func:`stretch_view`): a sitting pose folds the hips towards a front view,
where the stretch would be seen edge-on (views are chosen in :mod:`.views`).
Each panel is sized to the garment's outline so the garment fills it.

matplotlib is optional (``pip install usd_skin_transfer[report]``); it is
imported only when a picture is drawn, and only through its object API with
the Agg canvas, so no global backend is changed.
"""

import logging
from pathlib import Path

import numpy as np

from .metrics import stretch
from .views import STRETCH_VMAX, project, stretch_view, view_axes

log = logging.getLogger(__name__)

MATCHED_RGBA = (0.20, 0.40, 0.85, 1.0)
INPAINTED_RGBA = (1.0, 1.0, 1.0, 1.0)
FALLBACK_RGBA = (1.0, 0.55, 0.10, 1.0)
#: Panel height and the figure's largest width, inches.
PANEL_HEIGHT, MAX_WIDTH = 4.2, 16.0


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


def _extent(xy):
    """(xmin, xmax, ymin, ymax) of screen points with a small margin."""
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = 0.03 * max(float(np.max(hi - lo)), 1e-12)
    return lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad


def _fit(extent, width, height):
    """``extent`` grown about its centre to the box's shape (so no axis is squashed)."""
    cx, cy = (extent[0] + extent[1]) / 2, (extent[2] + extent[3]) / 2
    scale = max((extent[1] - extent[0]) / width, (extent[3] - extent[2]) / height)
    return cx - scale * width / 2, cx + scale * width / 2, cy - scale * height / 2, cy + scale * height / 2


def _draw_mesh(ax, poly_cls, xy, depth, faces, face_rgba, extent):
    """Paint faces back to front, ``extent`` (already the box's shape) filling the axes."""
    F = np.asarray(faces, dtype=np.int64)
    order = np.argsort(depth[F].mean(axis=1))
    ax.add_collection(poly_cls(xy[F[order]], facecolors=face_rgba[order],
                               edgecolors=(0, 0, 0, 0.15), linewidths=0.1))
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_facecolor((0.85, 0.85, 0.85))
    ax.set_xticks([])
    ax.set_yticks([])


def panel_widths(extents, height=PANEL_HEIGHT, max_width=MAX_WIDTH):
    """Panel (width, height) in inches, each the shape of its garment's outline.

    Parameters
    ----------
    extents : sequence of (xmin, xmax, ymin, ymax)
    height, max_width : float
        Panel height; the panels' total width is kept within ``max_width`` by
        lowering them all.

    Returns
    -------
    widths : list of float
    height : float
    """
    aspects = [np.clip((e[1] - e[0]) / max(e[3] - e[2], 1e-12), 0.45, 4.0) for e in extents]
    height = min(height, max_width / sum(aspects))
    return [float(a * height) for a in aspects], float(height)


def garment_picture(path, title, points, faces, status, panels, axes=None, view=None):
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
        The body's ``(left, up, front)`` for the rest panel; default +X, +Y, +Z.
    view : tuple of three (3,) arrays, optional
        ``(screen right, up, towards the viewer)`` of the posed panels
        (:func:`view_axes`); default ``axes``.

    Returns
    -------
    Path
        ``path``.
    """
    cm, colormaps, colors, canvas_cls, poly_cls, figure_cls = _matplotlib()
    axes = axes or ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    view = view or axes
    rest = project(points, *axes)
    posed = [project(p, *view) for _, p, _ in panels]
    # Each panel fits its own outline: a torn closest-point garment reaching the hands
    # must not shrink ours to a speck.
    extents = [_extent(xy) for xy, _ in [rest] + posed]
    widths, height = panel_widths(extents)
    extents = [_fit(e, w, height) for e, w in zip(extents, widths)]
    gap, bar, top, bottom = 0.3, 1.0 if panels else 0.2, 0.9, 0.15
    fig_w, fig_h = sum(widths) + gap * (len(widths) + 1) + bar, height + top + bottom
    fig = figure_cls(figsize=(fig_w, fig_h), dpi=100)
    canvas_cls(fig)
    x = gap
    boxes = []
    for w in widths:
        boxes.append(fig.add_axes([x / fig_w, bottom / fig_h, w / fig_w, height / fig_h]))
        x += w + gap
    _draw_mesh(boxes[0], poly_cls, *rest, faces, status_face_colors(faces, *status), extents[0])
    boxes[0].set_title("matched blue, inpainted white,\nfallback orange", fontsize=8)
    norm = colors.Normalize(0.0, STRETCH_VMAX)
    cmap = colormaps["magma_r"]
    for box, (label, _, values), (xy, depth), extent in zip(boxes[1:], panels, posed, extents[1:]):
        rgba = cmap(norm(np.nan_to_num(values, nan=STRETCH_VMAX, posinf=STRETCH_VMAX)))
        _draw_mesh(box, poly_cls, xy, depth, faces, rgba, extent)
        box.set_title(label, fontsize=9)
    if panels:
        bar_axes = fig.add_axes([x / fig_w, (bottom + 0.15 * height) / fig_h, 0.15 / fig_w,
                                 0.7 * height / fig_h])
        fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), cax=bar_axes,
                     label="stretch |log(l / l0)|")
    fig.suptitle(title, fontsize=10, y=1.0 - 0.12 / fig_h, va="top")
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
        The body's ``(left, up, front)`` (:func:`.body_axes.view_frame`); default
        +X, +Y, +Z.

    Returns
    -------
    Path
    """
    from .metrics import lbs

    axes = axes or ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    methods = (("closest point", closest_weights), ("ours", our_weights))
    results = [stretch(points, faces, W, poses) for _, W in methods]
    k = worst_pose(results)
    posed = [lbs(points, W, poses[k].skinning_transforms) for _, W in methods]
    values = [face_stretch(s, k) for s in results]
    degrees, name = stretch_view(points, posed[0], faces, np.fmax(values[0], values[1]), axes)
    seen = "" if degrees == 0.0 else f", from the {name}"
    panels = [(f"{label}\n{poses[k].name}{seen}", P, v)
              for (label, _), P, v in zip(methods, posed, values)]
    return garment_picture(path, title, points, faces, status, panels, axes,
                           view=view_axes(axes, degrees))


__all__ = [
    "face_stretch", "garment_picture", "panel_widths", "status_face_colors", "transfer_picture",
    "worst_pose",
]
