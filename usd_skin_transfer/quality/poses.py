"""Test poses for judging a transfer by deforming it, built from joint roles.

Joint roles come from names (:mod:`.skeleton_roles`). Each pose rotates a few
joints about the body's own axes (up, left, front) at their rest pivots;
rotations compose down the hierarchy, so a shoulder
rotation carries the elbow.  Because the extra rotation of joint ``j`` is
expressed in skeleton space as ``Δ_j = R_j · Δ_parent(j)`` (row vectors, ``R_j``
rotating about the bind position of ``j``), the skinning transform
``inv(bind_j) · posed_j`` with ``posed_j = bind_j · Δ_j`` is ``Δ_j`` itself,
exactly what ``UsdSkel.SkeletonQuery.ComputeSkinningTransforms`` returns.
"""

import dataclasses
import logging

import numpy as np

from .body_axes import BodyFrame, body_frame, rotation_about, unit, up_vector
from .skeleton_roles import find_roles, hand_roles, topological_order

log = logging.getLogger(__name__)

@dataclasses.dataclass(frozen=True)
class Pose:
    """One test pose.

    Attributes
    ----------
    name : str
        Short identifier, e.g. ``"arms_raised"``.
    skinning_transforms : (J, 4, 4) float64 array
        Per joint ``inv(bind_j) · posed_j`` in skeleton space, row-vector
        convention, so that ``p' = Σ_j w_j · [p, 1] · X_j``.
    """

    name: str
    skinning_transforms: np.ndarray


def _signed_angle(axis, direction, target, degrees):
    """Angle sign so that rotating ``direction`` about ``axis`` moves it towards ``target``."""
    push = np.dot(np.cross(axis, direction), target)
    return degrees if push >= 0 else -degrees


def _compose(parents, local):
    """Chain per-joint extra rotations down the hierarchy.

    Parameters
    ----------
    parents : (J,) int array
    local : dict[int, (4, 4) array]
        Extra rotation of a joint about its own rest pivot, skeleton space.

    Returns
    -------
    (J, 4, 4) float64 array
        ``Δ_j = R_j · Δ_parent(j)``, the skinning transforms.
    """
    X = np.tile(np.eye(4), (len(parents), 1, 1))
    for j in topological_order(parents):
        own = local.get(j, np.eye(4))
        X[j] = own if parents[j] < 0 else own @ X[parents[j]]
    return X


class _PoseBuilder:
    """Holds positions, roles and axes; builds the per-joint rotations of each pose."""

    def __init__(self, positions, roles, frame):
        self.P, self.roles, self.f = positions, roles, frame

    def has(self, *names):
        return all(n in self.roles for n in names)

    def direction(self, role, child_role, fallback):
        """Rest direction of a bone (child − joint), or ``fallback``."""
        if child_role in self.roles:
            d = unit(self.P[self.roles[child_role]] - self.P[self.roles[role]])
            if d is not None:
                return d
        return np.asarray(fallback, dtype=np.float64)

    def turn(self, role, axis, direction, target, degrees):
        """``{joint: rotation}`` moving ``direction`` by ``degrees`` towards ``target``."""
        j = self.roles[role]
        angle = _signed_angle(axis, direction, target, degrees)
        return {j: rotation_about(axis, angle, self.P[j])}

    def towards(self, role, direction, target, degrees, fallback_axis):
        """Rotate about ``direction × target`` (the plane holding both)."""
        axis = unit(np.cross(direction, target))
        return self.turn(role, fallback_axis if axis is None else axis, direction, target, degrees)

    def arm(self, side):
        sign = 1.0 if side == "L" else -1.0
        return self.direction(f"upperarm_{side}", f"forearm_{side}", sign * self.f.left)

    def leg(self, side):
        return self.direction(f"thigh_{side}", f"calf_{side}", -self.f.up)


def _arms_frontal(b, degrees, target):
    """Both upper arms rotated in the frontal plane towards ``target`` (±up)."""
    if not b.has("upperarm_L", "upperarm_R"):
        return None
    rot = {}
    for s in "LR":
        rot.update(b.turn(f"upperarm_{s}", b.f.front, b.arm(s), target, degrees))
    return rot


def _arms_forward(b):
    """Upper arms 80° towards the front, elbows bent 40° further."""
    if not b.has("upperarm_L", "upperarm_R", "forearm_L", "forearm_R"):
        return None
    rot = {}
    for s in "LR":
        rot.update(b.towards(f"upperarm_{s}", b.arm(s), b.f.front, 80.0, b.f.left))
        fore = b.direction(f"forearm_{s}", f"_hand_{s}", b.arm(s))
        rot.update(b.towards(f"forearm_{s}", fore, b.f.front, 40.0, b.f.left))
    return rot


def _stride(b):
    """Left hip flexed 45° (knee bent 60°), right hip extended 30°."""
    if not b.has("thigh_L", "thigh_R", "calf_L"):
        return None
    rot = b.turn("thigh_L", b.f.left, b.leg("L"), b.f.front, 45.0)
    rot.update(b.turn("thigh_R", b.f.left, b.leg("R"), -b.f.front, 30.0))
    rot.update(b.turn("calf_L", b.f.left, -b.f.up, -b.f.front, 60.0))
    return rot


def _straddle(b):
    """Both hips abducted 35° in the frontal plane."""
    if not b.has("thigh_L", "thigh_R"):
        return None
    rot = b.turn("thigh_L", b.f.front, b.leg("L"), b.f.left, 35.0)
    rot.update(b.turn("thigh_R", b.f.front, b.leg("R"), -b.f.left, 35.0))
    return rot


def _sitting(b):
    """Hips flexed 80°, knees bent 85°."""
    if not b.has("thigh_L", "thigh_R", "calf_L", "calf_R"):
        return None
    rot = {}
    for s in "LR":
        rot.update(b.turn(f"thigh_{s}", b.f.left, b.leg(s), b.f.front, 80.0))
        rot.update(b.turn(f"calf_{s}", b.f.left, -b.f.up, -b.f.front, 85.0))
    return rot


def _spine_twist(b):
    """Spine 30°, chest 25°, neck 20° about the up axis (chest optional)."""
    if not b.has("spine", "neck"):
        return None
    rot = {}
    for role, degrees in (("spine", 30.0), ("chest", 25.0), ("neck", 20.0)):
        if role in b.roles and b.roles[role] not in rot:
            j = b.roles[role]
            rot[j] = rotation_about(b.f.up, degrees, b.P[j])
    return rot


#: The roles each pose turns (``_hand_*`` and ``chest`` are optional refinements).
POSE_ROLES = {
    "arms_raised": ("upperarm_L", "upperarm_R"),
    "arms_lowered": ("upperarm_L", "upperarm_R"),
    "arms_forward": ("upperarm_L", "upperarm_R", "forearm_L", "forearm_R"),
    "stride": ("thigh_L", "thigh_R", "calf_L"),
    "straddle": ("thigh_L", "thigh_R"),
    "sitting": ("thigh_L", "thigh_R", "calf_L", "calf_R"),
    "spine_twist": ("spine", "neck"),
}

_POSES = (
    ("arms_raised", lambda b: _arms_frontal(b, 70.0, b.f.up)),
    ("arms_lowered", lambda b: _arms_frontal(b, 65.0, -b.f.up)),
    ("arms_forward", _arms_forward),
    ("stride", _stride),
    ("straddle", _straddle),
    ("sitting", _sitting),
    ("spine_twist", _spine_twist),
)



def test_poses(joint_names, parents, bind_transforms, up_axis="Y"):
    """Build the standard test poses for a humanoid skeleton.

    Parameters
    ----------
    joint_names : (J,) sequence of str
        Joint paths in skeleton order (``Skeleton.joints``).
    parents : (J,) int array
        Parent index per joint, -1 for roots.
    bind_transforms : (J, 4, 4) float array
        Bind transforms in skeleton space, row-vector convention (translation
        in row 3).
    up_axis : str, (3,) array or None
        Stage up axis (``"Y"``, ``"Z"`` or a skeleton-space vector), used only when
        hips→head is not available.

    Returns
    -------
    list[Pose]
        Among ``arms_raised, arms_lowered, arms_forward, stride, straddle,
        sitting, spine_twist``; a pose whose joints are missing is skipped
        (logged).  Empty when left and right cannot be identified and there
        is no spine.
    """
    parents = np.asarray(parents, dtype=np.int64)
    positions = np.asarray(bind_transforms, dtype=np.float64)[:, 3, :3]
    roles = find_roles(joint_names, parents)
    roles.update(hand_roles(joint_names, parents, roles))
    frame = body_frame(positions, roles, up_axis)
    if frame is None:
        log.info("test poses: no left/right arm or leg pair found; only spine poses possible")
        up = up_vector(up_axis)
        frame = BodyFrame(up=up, left=np.zeros(3), front=np.zeros(3))
        roles = {k: v for k, v in roles.items() if k in ("spine", "chest", "neck")}
    builder = _PoseBuilder(positions, roles, frame)
    poses = []
    for name, make in _POSES:
        rot = make(builder)
        if rot is None:
            log.info("test poses: skipping %s (joints not found)", name)
            continue
        poses.append(Pose(name, _compose(parents, rot)))
    return poses


# pytest would otherwise collect ``test_poses`` when a test module imports it by name.
test_poses.__test__ = False


def missing_roles(joint_names, parents):
    """The roles test poses need that no joint name gives, and the poses they cost.

    Parameters
    ----------
    joint_names : (J,) sequence of str
    parents : (J,) int array

    Returns
    -------
    roles : list of str
        Sorted; empty when every pose can be built.
    poses : list of str
        The poses that cannot be built, in :data:`POSE_ROLES` order.
    """
    found = find_roles(joint_names, np.asarray(parents, dtype=np.int64))
    if not any(f"{r}_L" in found and f"{r}_R" in found for r in ("upperarm", "thigh")):
        # No left/right pair: only the spine is usable (see test_poses).
        found = {k: v for k, v in found.items() if k in ("spine", "chest", "neck")}
    missing = {r for needs in POSE_ROLES.values() for r in needs if r not in found}
    lost = [name for name, needs in POSE_ROLES.items() if any(r in missing for r in needs)]
    return sorted(missing), lost


def missing_roles_message(joint_names, parents):
    """One sentence naming the missing roles and the skipped poses, or None when none is missing."""
    roles, lost = missing_roles(joint_names, parents)
    if not roles:
        return None
    examples = ", ".join(repr(str(n).split("/")[-1]) for n in list(joint_names)[:4])
    return (f"no joint is recognised as {', '.join(roles)} (joints are named like {examples}); "
            f"test poses skipped: {', '.join(lost)}")

