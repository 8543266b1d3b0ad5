"""Test poses: joint naming styles, directions of motion, rigidity."""

import numpy as np
import pytest

from usd_skin_transfer.quality.body_axes import rotation_about
from usd_skin_transfer.quality.poses import test_poses as make_poses
from usd_skin_transfer.quality.skeleton_roles import find_roles, leaf_key

# A T-pose humanoid, +Y up, facing +Z (so the character's left is +X).
# (name per style, parent index, position)
_SKELETON = [
    # mixamo       vrm             unreal          l_prefix        suffix
    (("Hips", "hips", "pelvis", "Pelvis", "Hips"), -1, (0.0, 1.0, 0.0)),
    (("Spine", "spine", "spine_01", "Spine1", "Spine"), 0, (0.0, 1.1, 0.0)),
    (("Spine1", "chest", "spine_02", "Spine2", "Chest"), 1, (0.0, 1.25, 0.0)),
    (("Neck", "neck", "neck_01", "Neck", "Neck"), 2, (0.0, 1.5, 0.0)),
    (("Head", "head", "head", "Head", "Head"), 3, (0.0, 1.6, 0.0)),
    (("LeftArm", "leftUpperArm", "upperarm_l", "L_UpperArm", "UpperArm_L"), 2, (0.2, 1.45, 0.0)),
    (("LeftForeArm", "leftLowerArm", "lowerarm_l", "L_Elbow", "ForeArm_L"), 5, (0.45, 1.45, 0.0)),
    (("LeftHand", "leftHand", "hand_l", "L_Wrist", "Hand_L"), 6, (0.7, 1.45, 0.0)),
    (("RightArm", "rightUpperArm", "upperarm_r", "R_UpperArm", "UpperArm_R"), 2, (-0.2, 1.45, 0.0)),
    (("RightForeArm", "rightLowerArm", "lowerarm_r", "R_Elbow", "ForeArm_R"), 8, (-0.45, 1.45, 0.0)),
    (("RightHand", "rightHand", "hand_r", "R_Wrist", "Hand_R"), 9, (-0.7, 1.45, 0.0)),
    (("LeftUpLeg", "leftUpperLeg", "thigh_l", "L_Hip", "Thigh_L"), 0, (0.1, 0.95, 0.0)),
    (("LeftLeg", "leftLowerLeg", "calf_l", "L_Knee", "Knee_L"), 11, (0.1, 0.5, 0.0)),
    (("LeftFoot", "leftFoot", "foot_l", "L_Ankle", "Foot_L"), 12, (0.1, 0.08, 0.0)),
    (("RightUpLeg", "rightUpperLeg", "thigh_r", "R_Hip", "Thigh_R"), 0, (-0.1, 0.95, 0.0)),
    (("RightLeg", "rightLowerLeg", "calf_r", "R_Knee", "Knee_R"), 14, (-0.1, 0.5, 0.0)),
    (("RightFoot", "rightFoot", "foot_r", "R_Ankle", "Foot_R"), 15, (-0.1, 0.08, 0.0)),
]
STYLES = ("mixamo", "vrm", "unreal", "l_prefix", "suffix")
ALL_POSES = ["arms_raised", "arms_lowered", "arms_forward", "stride", "straddle", "sitting",
             "spine_twist"]
LEFT_HAND, RIGHT_HAND, LEFT_FOOT, LEFT_ELBOW = 7, 10, 13, 6


def skeleton(style="mixamo", prefix="", rotation=None, keep=None):
    """Joint paths, parents, bind transforms (row-vector) of the synthetic humanoid."""
    rows = [r for i, r in enumerate(_SKELETON) if keep is None or i in keep]
    old = [i for i in range(len(_SKELETON)) if keep is None or i in keep]
    parents = np.array([old.index(r[1]) if r[1] >= 0 else -1 for r in rows])
    names = [prefix + r[0][STYLES.index(style)] for r in rows]
    paths = []
    for j, name in enumerate(names):
        paths.append(name if parents[j] < 0 else paths[parents[j]] + "/" + name)
    bind = np.tile(np.eye(4), (len(rows), 1, 1))
    R = np.eye(3) if rotation is None else rotation
    bind[:, :3, :3] = R
    bind[:, 3, :3] = np.array([r[2] for r in rows]) @ R
    return paths, parents, bind


def joint_positions(bind, X):
    """Posed joint positions: rest position through each joint's own skinning transform."""
    c = np.hstack([bind[:, 3, :3], np.ones((len(bind), 1))])
    return np.einsum("ji,jik->jk", c, X[:, :, :3])


def by_name(poses):
    return {p.name: p for p in poses}


@pytest.mark.parametrize("style", STYLES)
def test_every_naming_style_gives_all_poses(style):
    paths, parents, bind = skeleton(style)
    assert [p.name for p in make_poses(paths, parents, bind, "Y")] == ALL_POSES


def test_namespace_prefix_and_case_are_ignored():
    paths, parents, bind = skeleton("mixamo", prefix="mixamorig:")
    paths = [p.upper() for p in paths]
    assert [p.name for p in make_poses(paths, parents, bind, "Y")] == ALL_POSES
    assert leaf_key("Hips/mixamorig:LeftForeArm") == ("L", "forearm")
    assert leaf_key("pelvis/thigh_l") == ("L", "thigh")
    assert leaf_key("R_Knee") == ("R", "knee")


def test_smpl_style_shoulder_is_taken_as_the_forearms_parent():
    paths, parents, bind = skeleton("l_prefix")
    paths = [p.replace("L_UpperArm", "L_Shoulder").replace("R_UpperArm", "R_Shoulder") for p in paths]
    roles = find_roles(paths, parents)
    assert roles["upperarm_L"] == 5 and roles["upperarm_R"] == 8


@pytest.mark.parametrize("style", STYLES)
def test_arms_raised_moves_both_hands_up_symmetrically(style):
    paths, parents, bind = skeleton(style)
    pose = by_name(make_poses(paths, parents, bind, "Y"))["arms_raised"]
    rest, posed = bind[:, 3, :3], joint_positions(bind, pose.skinning_transforms)
    assert posed[LEFT_HAND, 1] > rest[LEFT_HAND, 1] + 0.3
    assert posed[RIGHT_HAND, 1] == pytest.approx(posed[LEFT_HAND, 1])
    assert posed[RIGHT_HAND, 0] == pytest.approx(-posed[LEFT_HAND, 0])
    # 70 degrees up in the frontal plane from the horizontal rest direction
    arm = posed[LEFT_HAND] - posed[5]
    assert np.degrees(np.arctan2(arm[1], arm[0])) == pytest.approx(70.0)
    assert abs(arm[2]) < 1e-12


def test_directions_of_the_other_poses():
    paths, parents, bind = skeleton()
    poses = by_name(make_poses(paths, parents, bind, "Y"))
    rest = bind[:, 3, :3]
    moved = {n: joint_positions(bind, p.skinning_transforms) - rest for n, p in poses.items()}
    assert moved["arms_lowered"][LEFT_HAND, 1] < -0.3
    assert moved["arms_forward"][LEFT_HAND, 2] > 0.3 and moved["arms_forward"][RIGHT_HAND, 2] > 0.3
    assert moved["stride"][LEFT_FOOT, 2] > 0.1              # flexed hip: left foot forward
    assert moved["straddle"][LEFT_FOOT, 0] > 0.2            # left foot out to the left
    assert moved["sitting"][LEFT_FOOT, 2] > 0.3             # thighs forward, shins down
    assert np.allclose(moved["spine_twist"][[0, 11, 14]], 0.0)   # hips and legs stay


@pytest.mark.parametrize("style", STYLES)
def test_poses_keep_bone_lengths_and_are_rigid(style):
    paths, parents, bind = skeleton(style)
    rest = bind[:, 3, :3]
    kids = np.flatnonzero(parents >= 0)
    for pose in make_poses(paths, parents, bind, "Y"):
        X = pose.skinning_transforms
        posed = joint_positions(bind, X)
        bones = np.linalg.norm(posed[kids] - posed[parents[kids]], axis=1)
        assert np.allclose(bones, np.linalg.norm(rest[kids] - rest[parents[kids]], axis=1)), pose.name
        R = X[:, :3, :3]
        assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3)), pose.name
        assert np.allclose(np.linalg.det(R), 1.0) and np.allclose(X[:, :3, 3], 0.0)


def test_shoulder_rotation_carries_the_elbow():
    paths, parents, bind = skeleton()
    pose = by_name(make_poses(paths, parents, bind, "Y"))["arms_raised"]
    X = pose.skinning_transforms
    assert np.allclose(X[LEFT_ELBOW], X[5]) and np.allclose(X[LEFT_HAND], X[5])


def test_z_up_skeleton_raises_along_z():
    to_z = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])      # row-vector: y -> z
    paths, parents, bind = skeleton(rotation=to_z)
    poses = by_name(make_poses(paths, parents, bind, "Z"))
    posed = joint_positions(bind, poses["arms_raised"].skinning_transforms)
    assert posed[LEFT_HAND, 2] > bind[LEFT_HAND, 3, 2] + 0.3


def test_missing_joints_skip_their_poses():
    arms_and_spine = list(range(11))
    paths, parents, bind = skeleton(keep=arms_and_spine)
    names = [p.name for p in make_poses(paths, parents, bind, "Y")]
    assert names == ["arms_raised", "arms_lowered", "arms_forward", "spine_twist"]
    assert make_poses(["a", "a/b"], [-1, 0], np.tile(np.eye(4), (2, 1, 1)), "Y") == []


def test_rotation_about_keeps_the_pivot():
    M = rotation_about((0, 0, 1), 90.0, np.array([1.0, 2.0, 0.0]))
    assert np.allclose(np.array([1.0, 2.0, 0.0, 1.0]) @ M, [1, 2, 0, 1])
    assert np.allclose(np.array([2.0, 2.0, 0.0, 1.0]) @ M, [1, 3, 0, 1])
