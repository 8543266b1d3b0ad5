"""The body's own axes (up, left, front) from joint roles, and rotations about them.

Test poses (:mod:`.poses`) and the report's pictures turn the body about these
axes, so a character modelled Y-up or Z-up, facing +Z or −Y, poses alike.
"""

import dataclasses

import numpy as np

_UP_AXES = {"Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0), "X": (1.0, 0.0, 0.0)}


@dataclasses.dataclass(frozen=True)
class BodyFrame:
    """The body's own axes in skeleton space (unit, orthonormal).

    Attributes
    ----------
    up, left, front : (3,) float64 arrays
        ``left`` points to the character's left, ``front = left × up``.
    """

    up: np.ndarray
    left: np.ndarray
    front: np.ndarray


#: The stage's up axis is kept as the body's when hips -> head is within this many degrees.
UPRIGHT_DEGREES = 30.0


def up_vector(up_axis):
    """Unit vector of the stage up axis: ``"Y"``/``"Z"``/``"X"`` (``"Y"`` when unknown), or a (3,) vector."""
    if up_axis is not None and not isinstance(up_axis, str):
        v = unit(np.asarray(up_axis, dtype=np.float64))
        return np.array(_UP_AXES["Y"]) if v is None else v
    return np.array(_UP_AXES.get(str(up_axis or "Y").upper(), _UP_AXES["Y"]))


def unit(v):
    """``v / |v|`` or None for a (near) zero vector."""
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else None


def body_frame(positions, roles, up_axis="Y"):
    """Derive the body's up, left and front axes.

    Parameters
    ----------
    positions : (J, 3) float array
        Rest (bind) positions of the joints in skeleton space.
    roles : dict[str, int]
        Output of :func:`.skeleton_roles.find_roles`.
    up_axis : str, (3,) array or None
        Stage up axis (``"Y"``, ``"Z"`` or a vector in skeleton space), used when
        hips→head is unknown.

    Returns
    -------
    BodyFrame or None
        None when left and right cannot be told apart (no sided arm or leg pair).
    """
    up = None
    if "hips" in roles and "head" in roles:
        up = unit(positions[roles["head"]] - positions[roles["hips"]])
    if up is None:
        up = up_vector(up_axis)
    left = None
    for role in ("upperarm", "thigh"):
        if left is None and f"{role}_L" in roles and f"{role}_R" in roles:
            left = positions[roles[f"{role}_L"]] - positions[roles[f"{role}_R"]]
            left = unit(left - np.dot(left, up) * up)
    if left is None:
        return None
    return BodyFrame(up=up, left=left, front=np.cross(left, up))


def view_frame(positions, roles, up_axis):
    """The axes to look at the body with: always a frame, upright in the stage's up axis.

    The stage's up axis is the frame's up unless hips→head says the body stands
    otherwise (more than :data:`UPRIGHT_DEGREES` away); left comes from the sided
    joints, else it is the skeleton axis least aligned with up (X first), and
    ``front = left × up``, so a Y-up character facing +Z and a Z-up one facing −Y
    are both seen from the front with their left on the right of the picture.

    Parameters
    ----------
    positions : (J, 3) float array
        Rest joint positions, skeleton space.
    roles : dict[str, int]
    up_axis : str or (3,) array
        Stage up axis (a vector: in skeleton space).

    Returns
    -------
    BodyFrame
    """
    stage_up = up_vector(up_axis)
    frame = body_frame(positions, roles, stage_up)
    up = stage_up
    if frame is not None and np.degrees(np.arccos(np.clip(frame.up @ stage_up, -1, 1))) > UPRIGHT_DEGREES:
        up = frame.up
    left = None if frame is None else unit(frame.left - np.dot(frame.left, up) * up)
    if left is None:
        axis = np.eye(3)[int(np.argmin(np.abs(up) + np.array([0.0, 1e-6, 2e-6])))]
        left = unit(axis - np.dot(axis, up) * up)
    return BodyFrame(up=up, left=left, front=np.cross(left, up))


def rotation_about(axis, degrees, pivot):
    """Rigid 4×4 row-vector transform rotating about ``axis`` through ``pivot``.

    Parameters
    ----------
    axis : (3,) float array
        Rotation axis (normalised here); right-hand rule.
    degrees : float
        Angle.
    pivot : (3,) float array
        A point on the axis, kept fixed.

    Returns
    -------
    (4, 4) float64 array
        ``M`` with ``[p, 1] · M = [pivot + R (p − pivot), 1]``.
    """
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    t = np.radians(degrees)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R = np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * (K @ K)     # column-vector R
    M = np.eye(4)
    M[:3, :3] = R.T
    M[3, :3] = pivot - pivot @ R.T
    return M
