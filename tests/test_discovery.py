"""Tests of usd_skin_transfer.usd.discovery on tiny hand-built stages."""

import pytest
from pxr import Sdf, Usd, UsdGeom, UsdSkel

import usdbuild as ub
from usd_skin_transfer.errors import DiscoveryError
from usd_skin_transfer.usd.discovery import CharacterPlan, GarmentDescriptor, discover


def _only(plans):
    assert len(plans) == 1
    return plans[0]


def _garment_paths(plans):
    return [g.path for p in plans for g in p.garments]


def test_body_and_garment_found():
    ch = ub.make_character()
    plan = _only(discover(ch.stage))
    assert isinstance(plan, CharacterPlan)
    assert plan.skel_root == "/Char" and plan.skeleton == "/Char/Skel"
    assert plan.bodies == ("/Char/Body/Torso",)
    assert plan.garments == (GarmentDescriptor("/Char/Garments/Shirt", "/Char", "/Char/Skel", False),)
    assert plan.rigid == ()


def test_several_body_meshes_form_one_source():
    ch = ub.make_character(split_body=True, garments=("Shirt", "Coat"))
    plan = _only(discover(ch.stage))
    assert plan.bodies == ("/Char/Body/Torso", "/Char/Body/Arms")
    assert _garment_paths([plan]) == list(ch.garments)


def test_rigid_mesh_is_listed_not_a_source():
    ch = ub.make_character(rigid_head=True)
    plan = _only(discover(ch.stage))
    assert plan.rigid == ("/Char/Body/Head",)
    assert "/Char/Body/Head" not in plan.bodies
    assert "/Char/Body/Head" not in _garment_paths([plan])


def test_garment_under_scope_and_mesh_outside_skelroot_ignored():
    ch = ub.make_character(garments=())
    UsdGeom.Scope.Define(ch.stage, "/Char/Clothes")
    ub.add_garment(ch.stage, "/Char/Clothes/Skirt", *ub.garment_geometry())
    ub.add_garment(ch.stage, "/World/Prop", *ub.garment_geometry())
    assert _garment_paths(discover(ch.stage)) == ["/Char/Clothes/Skirt"]


def test_no_garments_gives_no_plan():
    assert discover(ub.make_character(garments=()).stage) == []


def test_previously_transferred_garment_is_flagged_not_a_body():
    ch = ub.make_character(garments=("Shirt", "Coat", "Vest"))
    shirt, coat, vest = ch.garments
    n = len(ub.garment_geometry()[0])
    for path in (shirt, coat):
        ub.bind_mesh(ch.stage, path, ch.skeleton, [[2, 1]] * n, [[0.7, 0.3]] * n)
    ub.mark_transferred(ch.stage, shirt)
    ch.stage.GetPrimAtPath(coat).AddAppliedSchema("SkinTransferAPI")
    ub.mark_transferred(ch.stage, vest)          # marked but never bound
    plan = _only(discover(ch.stage))
    assert plan.bodies == ("/Char/Body/Torso",)
    flags = {g.path: g.already_bound for g in plan.garments}
    assert flags == {shirt: True, coat: True, vest: False}


def test_unmarked_skinned_mesh_is_a_body():
    ch = ub.make_character(garments=("Shirt", "Coat"))
    n = len(ub.garment_geometry()[0])
    ub.bind_mesh(ch.stage, ch.garments[1], ch.skeleton, [[2]] * n, [[1.0]] * n)
    plan = _only(discover(ch.stage))
    assert plan.bodies == ("/Char/Body/Torso", ch.garments[1])
    assert _garment_paths([plan]) == [ch.garments[0]]


def test_garment_narrowing():
    ch = ub.make_character(garments=("Shirt", "Coat"))
    assert _garment_paths(discover(ch.stage, garments=["/Char/Garments/Coat"])) == ["/Char/Garments/Coat"]
    assert _garment_paths(discover(ch.stage, garments="/Char/Garments/Coat")) == ["/Char/Garments/Coat"]


@pytest.mark.parametrize("make, path, words", [
    (lambda s: None, "/Char/Garments/Nope", "does not exist"),
    (lambda s: None, "/Char/Garments", "must be a Mesh"),
    (lambda s: ub.add_garment(s, "/World/Prop", *ub.garment_geometry()), "/World/Prop", "not under any SkelRoot"),
    (lambda s: None, "/Char/Body/Head", "rigidly bound"),
])
def test_garment_narrowing_errors(make, path, words):
    ch = ub.make_character(rigid_head=True)
    make(ch.stage)
    with pytest.raises(DiscoveryError) as info:
        discover(ch.stage, garments=[path])
    assert str(info.value).startswith(f"<{path}>: ") and words in str(info.value)


def test_body_named_as_garment_is_rebound_from_the_other_bodies():
    ch = ub.make_character(split_body=True)
    plan = _only(discover(ch.stage, garments=["/Char/Body/Arms"]))
    assert plan.bodies == ("/Char/Body/Torso",)
    assert plan.garments == (GarmentDescriptor("/Char/Body/Arms", "/Char", "/Char/Skel", True),)
    with pytest.raises(DiscoveryError, match="</Char/Body/Torso>: no skinned body found"):
        discover(ub.make_character().stage, garments=["/Char/Body/Torso"])
    with pytest.raises(DiscoveryError, match="</Char/Body/Arms>: is named both"):
        discover(ch.stage, garments=["/Char/Body/Arms"], bodies=["/Char/Body/Arms"])


def test_body_narrowing():
    ch = ub.make_character(split_body=True)
    plan = _only(discover(ch.stage, bodies=["/Char/Body/Arms"]))
    assert plan.bodies == ("/Char/Body/Arms",)
    assert _garment_paths([plan]) == list(ch.garments)


@pytest.mark.parametrize("path, words", [
    ("/Char/Body/Nope", "does not exist"),
    ("/Char/Skel", "must be a Mesh"),
    ("/Char/Body/Head", "not a skinned body"),
    ("/Char/Garments/Shirt", "not a skinned body"),
])
def test_body_narrowing_errors(path, words):
    ch = ub.make_character(rigid_head=True)
    with pytest.raises(DiscoveryError) as info:
        discover(ch.stage, bodies=[path])
    assert str(info.value).startswith(f"<{path}>: ") and words in str(info.value)


def test_garment_of_other_character_than_named_body():
    ch = ub.make_character()
    ub.make_character(ch.stage, root="/Other")
    with pytest.raises(DiscoveryError, match="</Other/Garments/Shirt>: .*none of the chosen bodies"):
        discover(ch.stage, bodies=["/Char/Body/Torso"], garments=["/Other/Garments/Shirt"])
    plan = _only(discover(ch.stage, bodies=["/Other/Body/Torso"]))
    assert plan.skel_root == "/Other"


def test_garment_under_typeless_group_is_an_error():
    ch = ub.make_character(garments=())
    ch.stage.DefinePrim("/Char/Loose")              # typeless def: UsdSkel prunes here
    ub.add_garment(ch.stage, "/Char/Loose/Scarf", *ub.garment_geometry())
    with pytest.raises(DiscoveryError) as info:
        discover(ch.stage)
    assert str(info.value).startswith("</Char/Loose/Scarf>: ")
    assert "typeless prim </Char/Loose>" in str(info.value)


def test_garment_nested_under_body_is_an_error():
    ch = ub.make_character(garments=())
    ub.add_garment(ch.stage, "/Char/Body/Torso/Patch", *ub.garment_geometry())
    with pytest.raises(DiscoveryError, match="</Char/Body/Torso/Patch>: .*gprim </Char/Body/Torso>"):
        discover(ch.stage)


def test_missing_skeleton_target_is_an_error():
    ch = ub.make_character()
    UsdSkel.BindingAPI(ch.stage.GetPrimAtPath(ch.bodies[0])).GetSkeletonRel().SetTargets(
        [Sdf.Path("/Char/Missing")])
    with pytest.raises(DiscoveryError) as info:
        discover(ch.stage)
    message = str(info.value)
    assert message.startswith("</Char/Garments/Shirt>: no skinned body found under </Char>")
    assert "</Char/Missing>" in message


def _two_skeletons():
    """The character plus a second skeleton /Char/Kid/Skel with a body and a hat."""
    stage = ub.make_character(garments=()).stage
    ub.define_skeleton(stage, "/Char/Kid/Skel")
    ub.add_body(stage, "/Char/Kid/Body", "/Char/Kid/Skel", *ub.body_geometry())
    ub.add_garment(stage, "/Char/Kid/Hat", *ub.garment_geometry())
    return stage


def test_two_skeletons_nearest_body_wins():
    stage = _two_skeletons()
    ub.add_garment(stage, "/Char/Body/Shirt", *ub.garment_geometry())
    ub.add_garment(stage, "/Char/Garments/Scarf", *ub.garment_geometry())   # equally near both
    plans = discover(stage)
    assert [(p.skeleton, p.bodies, _garment_paths([p])) for p in plans] == [
        ("/Char/Kid/Skel", ("/Char/Kid/Body",), ["/Char/Kid/Hat", "/Char/Garments/Scarf"]),
        ("/Char/Skel", ("/Char/Body/Torso",), ["/Char/Body/Shirt"]),
    ]


def test_two_skeletons_inherited_skeleton_wins():
    stage = _two_skeletons()
    UsdSkel.BindingAPI.Apply(stage.GetPrimAtPath("/Char/Kid/Hat")).CreateSkeletonRel().SetTargets(
        [Sdf.Path("/Char/Skel")])
    plans = discover(stage)
    assert [(p.skeleton, _garment_paths([p])) for p in plans] == [("/Char/Skel", ["/Char/Kid/Hat"])]


def test_a_named_skeleton_without_a_body_is_overridden_with_a_warning(caplog):
    stage = ub.make_character(garments=("Shirt",)).stage
    ub.define_skeleton(stage, "/Char/Spare")
    shirt = stage.GetPrimAtPath("/Char/Garments/Shirt")
    UsdSkel.BindingAPI.Apply(shirt).CreateSkeletonRel().SetTargets([Sdf.Path("/Char/Spare")])
    with caplog.at_level("WARNING"):
        plans = discover(stage)
    assert [(p.skeleton, _garment_paths([p])) for p in plans] == [("/Char/Skel", ["/Char/Garments/Shirt"])]
    assert ("</Char/Garments/Shirt>: its skel:skeleton </Char/Spare> has no skinned body to take "
            "weights from; bound to </Char/Skel> instead") in caplog.text


def test_a_skeleton_named_by_the_skelroot_gives_no_warning(caplog):
    stage = ub.make_character(garments=("Shirt",)).stage
    UsdSkel.BindingAPI.Apply(stage.GetPrimAtPath("/Char")).CreateSkeletonRel().SetTargets([Sdf.Path("/Char/Skel")])
    with caplog.at_level("WARNING"):
        discover(stage)
    assert "skel:skeleton" not in caplog.text


def test_mesh_with_unusable_influences_is_not_a_garment():
    ch = ub.make_character(garments=("Shirt", "Coat"))
    n = len(ub.garment_geometry()[0])
    ub.bind_mesh(ch.stage, ch.garments[1], None, [[2]] * n, [[1.0]] * n)   # no skeleton anywhere
    plan = _only(discover(ch.stage))
    assert _garment_paths([plan]) == [ch.garments[0]]
    assert ch.garments[1] not in plan.bodies


def test_nested_skelroots_own_their_meshes():
    ch = ub.make_character()
    ub.make_character(ch.stage, root="/Char/Inner", garments=("Sock",))
    plans = discover(ch.stage)
    assert [(p.skel_root, p.bodies, _garment_paths([p])) for p in plans] == [
        ("/Char", ("/Char/Body/Torso",), ["/Char/Garments/Shirt"]),
        ("/Char/Inner", ("/Char/Inner/Body/Torso",), ["/Char/Inner/Garments/Sock"]),
    ]


def test_garment_below_instance_is_found():
    stage = ub.make_character(garments=()).stage
    ub.add_instanced_garment(stage)
    assert stage.GetPrimAtPath("/Char/Garments/Inst/Belt").IsInstanceProxy()
    assert _garment_paths(discover(stage)) == ["/Char/Garments/Inst/Belt"]


def test_layer_composition_garments_all_found(tmp_path):
    case = ub.write_layer_composition(tmp_path)
    stage = Usd.Stage.Open(case.root_layer)
    plan = _only(discover(stage))
    assert plan.bodies == (case.body,)
    assert sorted(_garment_paths([plan])) == sorted(case.garments.values())


def test_real_case_discovery(shared_cases):
    stage = Usd.Stage.Open(str(shared_cases / "rpm_dress_heels" / "stage.usda"))
    plan = _only(discover(stage))
    assert plan.skeleton == "/Root/Skel" and plan.bodies == ("/Root/Body/Body",)
    assert sorted(_garment_paths([plan])) == [
        "/Root/Garments/Wolf3D_Hair", "/Root/Garments/Wolf3D_Outfit_Footwear",
        "/Root/Garments/Wolf3D_Outfit_Top"]
