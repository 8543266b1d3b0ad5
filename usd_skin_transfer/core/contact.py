"""How close each garment point is to the body, and what that does to its solve.

Points in contact with the body (within ``contact_width`` × D) are left unsmoothed
and pulled hardest toward their closest-point weights; the pull fades to nothing at
D, and beyond D it reaches only points whose normals agree with the body's. Within
D, a point facing away from the body with another part of it behind (a sleeve's
underside facing the torso, the arm behind it) is not pulled either: the solve
drops it (:func:`.layers.another_part_behind`).
"""

import numpy as np


def contact(sq_dist, D, width):
    """How much each point is in contact with the body: 1 on it, 0 from D.

    The Gaussian of width ``width`` × D, lowered to reach zero at D: continuous,
    and nothing beyond D.

    Parameters
    ----------
    sq_dist : (n,) float array
        Squared distances to the body.
    D : float
        Matching distance.
    width : float
        Contact width as a fraction of D, in (0, 1).

    Returns
    -------
    (n,) float array in [0, 1]
    """
    reach = width * D
    floor = np.exp(-(D / reach) ** 2)
    return np.maximum(np.exp(-np.asarray(sq_dist) / (reach * reach)) - floor, 0.0) / (1.0 - floor)


def pull_weight(sq_dist, within_angle, D, width, reach):
    """Share of the full pull toward the closest-point weights, per point.

    Within D, the contact: there the pull is for points that failed only the angle
    test. Beyond D, only points that pass it, each as if it lay ``reach`` times
    closer: a garment standing farther off than its own D (a looser shoe, hair; a
    small garment's D is small) keeps near the body part its normals agree with,
    while a sleeve facing the torso is never pulled to it.

    Parameters
    ----------
    sq_dist : (n,) float array
    within_angle : (n,) bool array
        Whether each point's normal passes the angle test.
    D : float
    width : float
    reach : float
        How far the pull reaches, as a multiple of D (>= 1; 1 stops it at D).

    Returns
    -------
    (n,) float array in [0, 1], zero from ``reach`` × D
    """
    sq_dist = np.asarray(sq_dist)
    beyond = contact(sq_dist / (reach * reach), D, width) * within_angle
    return np.where(sq_dist <= D * D, contact(sq_dist, D, width), beyond)


def smoothing_ramp(sq_dist, D, width):
    """How much of a smoothing sweep each point takes: none in contact, all from D.

    Parameters
    ----------
    sq_dist : (n,) float array
    D : float
    width : float

    Returns
    -------
    (n,) float array in [0, 1], linear in the distance from ``width`` × D to D
    """
    return np.clip((np.sqrt(np.asarray(sq_dist)) / D - width) / (1.0 - width), 0.0, 1.0)


__all__ = ["contact", "pull_weight", "smoothing_ramp"]
