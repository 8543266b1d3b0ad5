"""Joint roles as USD spells them (no ``:`` in names), and no silent gap when roles are missing."""

import json
import logging
import math

import numpy as np
import pytest
from pxr import UsdSkel, Vt

import usdbuild
from test_poses import ALL_POSES, skeleton
from usd_skin_transfer import transfer_stage
from usd_skin_transfer.quality.poses import missing_roles, missing_roles_message, test_poses as make_poses
from usd_skin_transfer.quality.skeleton_roles import leaf_key, shared_prefix


@pytest.mark.parametrize("prefix", ["mixamorig_", "mixamorig1_", "mixamorig2_", "mixamorig12_",
                                    "mixamorig:", "Armature_", "rig_"])
def test_namespaced_mixamo_names_give_every_pose(prefix):
    paths, parents, bind = skeleton("mixamo", prefix=prefix)
    assert [p.name for p in make_poses(paths, parents, bind, "Y")] == ALL_POSES
    assert missing_roles(paths, parents) == ([], [])


def test_leaf_keys_of_the_rig_conventions():
    assert leaf_key("mixamorig_Hips/mixamorig_Spine/mixamorig_LeftArm") == ("L", "arm")
    assert leaf_key("mixamorig2_RightUpLeg") == ("R", "upleg")
    assert leaf_key("upper_arm_L") == ("L", "upperarm")
    assert leaf_key("lower_leg_R") == ("R", "lowerleg")
    assert leaf_key("J_Bip_L_UpperArm") == ("L", "upperarm")
    assert leaf_key("J_Bip_C_Spine") == ("", "spine")
    assert leaf_key("Bip01_L_Forearm") == ("L", "forearm")
    assert leaf_key("CC_Base_R_Thigh") == ("R", "thigh")
    assert leaf_key("DEF_upper_arm_L") == ("L", "upperarm")


def _snake_skeleton(names):
    """A VRM-like humanoid with the given 20 names (hips first, as in ``_VRM_SNAKE``)."""
    positions = {"hips": (0, 1.0, 0), "spine": (0, 1.1, 0), "chest": (0, 1.25, 0),
                 "upper_chest": (0, 1.35, 0), "neck": (0, 1.5, 0), "head": (0, 1.6, 0)}
    for side, sign in (("L", 1.0), ("R", -1.0)):
        positions.update({f"shoulder_{side}": (0.08 * sign, 1.42, 0), f"upper_arm_{side}": (0.2 * sign, 1.42, 0),
                          f"lower_arm_{side}": (0.45 * sign, 1.42, 0), f"hand_{side}": (0.7 * sign, 1.42, 0),
                          f"upper_leg_{side}": (0.1 * sign, 0.95, 0), f"lower_leg_{side}": (0.1 * sign, 0.5, 0),
                          f"foot_{side}": (0.1 * sign, 0.08, 0)})
    order = list(positions)
    parent_of = {"spine": "hips", "chest": "spine", "upper_chest": "chest", "neck": "upper_chest",
                 "head": "neck"}
    for side in "LR":
        parent_of.update({f"shoulder_{side}": "upper_chest", f"upper_arm_{side}": f"shoulder_{side}",
                          f"lower_arm_{side}": f"upper_arm_{side}", f"hand_{side}": f"lower_arm_{side}",
                          f"upper_leg_{side}": "hips", f"lower_leg_{side}": f"upper_leg_{side}",
                          f"foot_{side}": f"lower_leg_{side}"})
    parents = np.array([order.index(parent_of[n]) if n in parent_of else -1 for n in order])
    bind = np.tile(np.eye(4), (len(order), 1, 1))
    bind[:, 3, :3] = [positions[n] for n in order]
    return [names.get(n, n) for n in order], parents, bind


def test_vrm_snake_case_and_vroid_names_give_every_pose():
    names, parents, bind = _snake_skeleton({})
    assert [p.name for p in make_poses(names, parents, bind, "Y")] == ALL_POSES
    vroid = {n: "J_Bip_" + ("C_" + n.title().replace("_", "") if n[-2:] not in ("_L", "_R")
                            else n[-1] + "_" + n[:-2].title().replace("_", "")) for n in names}
    renamed, parents, bind = _snake_skeleton(vroid)
    assert renamed[7] == "J_Bip_L_UpperArm"
    assert [p.name for p in make_poses(renamed, parents, bind, "Y")] == ALL_POSES


def test_sides_are_never_taken_for_a_namespace():
    assert shared_prefix(["L_UpperArm", "L_Elbow", "L_Hip", "R_UpperArm", "R_Elbow"]) == ""
    assert shared_prefix(["Armature_Hips", "Armature_Spine", "Armature_LeftArm", "Root"]) == "armature_"


def test_missing_roles_are_named():
    names = [f"Bone_{i:03d}" for i in range(6)]
    parents = np.array([-1, 0, 1, 2, 1, 1])
    roles, lost = missing_roles(names, parents)
    assert "upperarm_L" in roles and "spine" in roles and lost == ALL_POSES
    message = missing_roles_message(names, parents)
    assert "upperarm_L" in message and "'Bone_000'" in message and "arms_raised" in message
    paths, parents, bind = skeleton("mixamo", keep=list(range(11)))     # no legs
    roles, lost = missing_roles(paths, parents)
    assert roles == ["calf_L", "calf_R", "thigh_L", "thigh_R"]
    assert lost == ["stride", "straddle", "sitting"]


def _renamed_character(path, rename):
    """The standard character with every joint's leaf renamed by ``rename``."""
    c = usdbuild.make_character(str(path), garments=("Shirt", "Coat"))
    joints = ["/".join(rename(p) for p in j.split("/")) for j in usdbuild.JOINTS]
    UsdSkel.Skeleton(c.stage.GetPrimAtPath(c.skeleton)).GetJointsAttr().Set(Vt.TokenArray(joints))
    c.stage.GetRootLayer().Save()
    return c


def _no_nan(value):
    if isinstance(value, dict):
        return all(_no_nan(v) for v in value.values())
    if isinstance(value, list):
        return all(_no_nan(v) for v in value)
    return not (isinstance(value, float) and math.isnan(value))


def test_a_mixamo_named_character_is_scored_under_every_pose(tmp_path, caplog):
    _renamed_character(tmp_path / "char.usda", lambda leaf: "mixamorig_" + leaf)
    report_file = tmp_path / "report.json"
    with caplog.at_level(logging.WARNING, logger="usd_skin_transfer"):
        report = transfer_stage(tmp_path / "char.usda", tmp_path / "out.usda", quality=True,
                                report=report_file)
    assert len(report.garments) == 2
    for garment in report.garments:
        assert len(garment.quality["poses"]) >= 5, garment.quality
        assert garment.quality["poses"] == ALL_POSES
        assert garment.quality["stretch_p99"] is not None and garment.quality["stretch_p999"] is not None
        # The standard garments sit 2 cm off the body: none within D/2, so no follow -- said so.
        assert garment.quality["follow"] is None
        assert "D/2" in garment.quality["why_missing"]["follow"]
        assert "missing_roles" not in garment.quality
    assert not [r for r in caplog.records if "no joint is recognised" in r.getMessage()]
    assert _no_nan(json.loads(report_file.read_text()))


def test_unknown_joint_names_warn_once_and_say_why_in_the_report(tmp_path, caplog):
    counter = iter(range(100))
    _renamed_character(tmp_path / "char.usda", lambda leaf: f"Bone_{next(counter):03d}")
    report_file = tmp_path / "report.json"
    with caplog.at_level(logging.WARNING, logger="usd_skin_transfer"):
        transfer_stage(tmp_path / "char.usda", tmp_path / "out.usda", quality=True,
                       report=report_file)
    warnings = [r.getMessage() for r in caplog.records if "no joint is recognised" in r.getMessage()]
    assert len(warnings) == 1 and warnings[0].startswith("</Char/Skel>: ")
    assert "upperarm_L" in warnings[0] and "spine_twist" in warnings[0]
    text = report_file.read_text()
    assert "NaN" not in text
    for garment in json.loads(text)["garments"]:
        assert garment["quality"]["poses"] == []
        assert "upperarm_L" in garment["quality"]["missing_roles"]
        assert garment["quality"]["unscored"].startswith("no joint is recognised as ")
