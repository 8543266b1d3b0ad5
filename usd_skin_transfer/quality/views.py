"""Which way to look at a garment: the body's front, or the side that shows a pose's stretch.

Views are orthographic and turn about the body's up axis (the stage's, see
:func:`.body_axes.view_frame`), so a picture is always upright: a Z-up
character is seen from its front like a Y-up one, never from above.
"""

import numpy as np

from .body_axes import rotation_about

#: Stretch (|log length ratio|) at the top of the pictures' colour scale; more counts the same.
STRETCH_VMAX = 0.5
#: Views of a posed garment: degrees about the body's up axis from the front (positive
#: towards the character's left), and their names.
VIEWS = ((0.0, "front"), (45.0, "front left"), (-45.0, "front right"), (90.0, "left"),
         (-90.0, "right"), (135.0, "back left"), (-135.0, "back right"), (180.0, "back"))
#: Another view is chosen over the front only if it hides this much less of the motion
#: (a fraction of the stretched points' total displacement).
FRONT_MARGIN = 0.25
#: Below this stretch nothing is worth turning round for: the front is kept.
MIN_STRETCH = 0.02


def project(points, left, up, front):
    """Screen coordinates of points seen along ``-front``.

    Parameters
    ----------
    points : (n, 3) float array
    left, up, front : (3,) float arrays
        The view's axes (for the front view, the body's): ``left`` is drawn to the
        right (the character faces the viewer), ``up`` upwards, ``front`` towards
        the viewer.

    Returns
    -------
    xy : (n, 2) float64 array
        Screen coordinates.
    depth : (n,) float64 array
        Distance towards the viewer.
    """
    P = np.asarray(points, dtype=np.float64)
    return np.stack([P @ np.asarray(left), P @ np.asarray(up)], axis=1), P @ np.asarray(front)


def view_axes(axes, degrees):
    """The body's ``(left, up, front)`` turned ``degrees`` about ``up`` (the viewer walks round).

    Parameters
    ----------
    axes : tuple of three (3,) arrays
    degrees : float
        0 is the front; positive moves the viewer towards the character's left.

    Returns
    -------
    tuple of three (3,) float64 arrays
        ``(screen right, up, towards the viewer)``.
    """
    left, up, front = (np.asarray(a, dtype=np.float64) for a in axes)
    toward = front @ rotation_about(up, degrees, np.zeros(3))[:3, :3]
    return np.cross(up, toward), up, toward


def stretch_view(rest, posed, faces, values, axes):
    """The view of :data:`VIEWS` that sees the stretched part's motion side-on.

    A projection keeps lengths in the picture's plane and hides those along the
    line of sight, so the view is the one that hides the least of how the
    stretched points moved (their displacement, weighted by the stretch of
    their faces); the front wins unless another view hides :data:`FRONT_MARGIN`
    of that motion less, or when nothing stretches by :data:`MIN_STRETCH`. Arms raised
    are seen from the front, a sitting pose or a stride from the side.

    Parameters
    ----------
    rest, posed : (n, 3) float arrays
        Points at rest and in the pose.
    faces : (m, 3) int array
    values : (m,) float array
        Per-face stretch (NaN and inf count as :data:`STRETCH_VMAX`).
    axes : tuple of three (3,) arrays
        The body's ``(left, up, front)``.

    Returns
    -------
    (float, str)
        Degrees and name of the view.
    """
    F = np.asarray(faces, dtype=np.int64)
    moved = np.asarray(posed, dtype=np.float64) - np.asarray(rest, dtype=np.float64)
    face_weight = np.clip(np.nan_to_num(values, nan=STRETCH_VMAX, posinf=STRETCH_VMAX), 0, STRETCH_VMAX)
    if not face_weight.size or face_weight.max() < MIN_STRETCH:
        return VIEWS[0]
    weight = np.zeros(len(moved))
    for corner in range(3):
        np.maximum.at(weight, F[:, corner], face_weight)
    moved = np.nan_to_num(moved) * weight[:, None]
    total = float(np.linalg.norm(moved, axis=1).sum())
    hidden = [float(np.abs(moved @ view_axes(axes, deg)[2]).sum()) for deg, _ in VIEWS]
    best = int(np.argmin(hidden))
    if hidden[0] - hidden[best] <= FRONT_MARGIN * total:
        best = 0
    return VIEWS[best]


__all__ = ["FRONT_MARGIN", "MIN_STRETCH", "STRETCH_VMAX", "VIEWS", "project", "stretch_view", "view_axes"]
