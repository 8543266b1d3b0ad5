"""transfer_stage end to end on tiny stages: both modes, layering, idempotence, posing."""

import json
import os

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt
from scipy.spatial import cKDTree

import usdbuild
from usd_skin_transfer import transfer_stage
from usd_skin_transfer.usd import verification


def snapshot(directory):
    """File name -> bytes of every file in ``directory`` (recursively)."""
    out = {}
    for root, _, names in os.walk(directory):
        for name in names:
            path = os.path.join(root, name)
            with open(path, "rb") as handle:
                out[os.path.relpath(path, directory)] = handle.read()
    return out


def assert_verified(path, garments, skeleton):
    stage = Usd.Stage.Open(str(path))
    found = verification.verify_garments(stage, {g: skeleton for g in garments})
    assert found.ok, [f.message for f in found.findings]
    return stage


def character_with_distractors(directory, **kwargs):
    """Standard character in ``char.usda`` plus ``props.usda`` (sublayer) holding a mesh
    outside the SkelRoot and a rigidly bound hat."""
    props = usdbuild.new_stage(str(directory / "props.usda"))
    usdbuild.add_mesh(props, "/Props/Rock", *usdbuild.box((2, 0, 0), (0.3, 0.3, 0.3)))
    props.OverridePrim("/Char")
    UsdGeom.Xform.Define(props, "/Char/Acc")
    usdbuild.add_mesh(props, "/Char/Acc/Hat", *usdbuild.box((0, 1.75, 0), (0.2, 0.1, 0.2)))
    usdbuild.bind_mesh(props, "/Char/Acc/Hat", "/Char/Skel", [[usdbuild.HEAD]], [[1.0]],
                       constant=True)
    props.GetRootLayer().Save()
    path = directory / "char.usda"
    c = usdbuild.make_character(str(path), **kwargs)
    c.stage.GetRootLayer().subLayerPaths.append("./props.usda")
    c.stage.GetRootLayer().Save()
    return path, c


def test_overlay_mode(tmp_path):
    src, c = character_with_distractors(tmp_path, garments=("Shirt", "Coat"))
    before = snapshot(tmp_path)
    out = tmp_path / "out" / "char.skin.usda"
    out.parent.mkdir()
    report = transfer_stage(src, out)
    assert [g.status for g in report.garments] == ["bound", "bound"]
    assert report.written == [str(out)]
    assert [g.layer for g in report.garments] == [str(out), str(out)]
    assert snapshot(tmp_path) == {**before, "out/char.skin.usda": out.read_bytes()}
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert list(layer.subLayerPaths) == ["../char.usda"]
    assert layer.defaultPrim == "Char"
    stage = assert_verified(out, c.garments, c.skeleton)
    for distractor in ("/Props/Rock", "/Char/Acc/Hat"):
        assert not stage.GetPrimAtPath(distractor).GetPrimStack()[0].layer.identifier.endswith(
            "char.skin.usda")


def test_in_place_mode_and_distractors(tmp_path):
    src, c = character_with_distractors(tmp_path)
    before = snapshot(tmp_path)
    report = transfer_stage(src)
    assert report.written == [str(src)]
    after = snapshot(tmp_path)
    assert after["props.usda"] == before["props.usda"]
    assert after["char.usda"] != before["char.usda"]
    stage = assert_verified(src, c.garments, c.skeleton)
    hat = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Char/Acc/Hat"))
    assert hat.GetJointIndicesPrimvar().GetInterpolation() == UsdGeom.Tokens.constant
    assert not stage.GetPrimAtPath("/Props/Rock").HasAPI(UsdSkel.BindingAPI)


def test_layer_composition_in_place(tmp_path):
    case = usdbuild.write_layer_composition(tmp_path)
    before = snapshot(tmp_path)
    report = transfer_stage(case.root_layer)
    assert {g.path: g.status for g in report.garments} == {p: "bound" for p in case.garments.values()}
    after = snapshot(tmp_path)
    changed = {name for name in before if before[name] != after[name]}
    # Each garment in its own defining layer (sublayer, reference, payload .usdc); body untouched.
    assert changed == {"pants_sub.usda", "shirt.usda", "hat.usdc", "jacket.usda"}
    assert set(after) == set(before)                    # no temp files left behind
    assert Sdf.FileFormat.FindById("usdc").CanRead(str(tmp_path / "hat.usdc"))
    assert_verified(case.root_layer, case.garments.values(), case.skeleton)


def test_layer_composition_overlay(tmp_path):
    case = usdbuild.write_layer_composition(tmp_path)
    before = snapshot(tmp_path)
    out = tmp_path / "shot.skin.usdc"
    transfer_stage(case.root_layer, out)
    after = snapshot(tmp_path)
    assert {k: v for k, v in after.items() if k != "shot.skin.usdc"} == before
    assert Sdf.FileFormat.FindById("usdc").CanRead(str(out))
    assert_verified(out, case.garments.values(), case.skeleton)


def test_garment_with_own_transform_under_moved_root(tmp_path):
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(
        str(path), garments={"Coat": usdbuild.matrix((0.1, 0.2, 0), (0, 1, 0), 30)},
        root_xform=usdbuild.matrix((1, 0, 2)), skeleton_offset=(0.0, 0.5, 0.0))
    report = transfer_stage(path)
    assert report.garments[0].status == "bound"
    assert_verified(path, c.garments, c.skeleton)


def test_second_run_changes_nothing(tmp_path):
    case = usdbuild.write_layer_composition(tmp_path)
    transfer_stage(case.root_layer)
    out = tmp_path / "again.usda"
    transfer_stage(case.root_layer, out)
    first = snapshot(tmp_path)
    report = transfer_stage(case.root_layer)
    assert {g.status for g in report.garments} == {"skipped"}
    assert report.written == []
    transfer_stage(out)                                  # in place on the overlay
    transfer_stage(case.root_layer, out)                 # overlay again
    assert snapshot(tmp_path) == first


def test_an_asset_used_twice_settles_after_one_run(tmp_path):
    """A shot holding the character twice (a crowd): both uses write the same binding into
    the shared asset, so a second run in place changes nothing."""
    (tmp_path / "asset").mkdir()
    usdbuild.write_layer_composition(tmp_path / "asset")
    shot = usdbuild.new_stage(str(tmp_path / "shot.usda"))
    for name, moved in (("A", (0, 0, 0)), ("B", (3, 0, 1))):
        prim = shot.DefinePrim(f"/World/{name}")
        prim.GetReferences().AddReference("./asset/shot.usda")
        usdbuild.set_xform(prim, usdbuild.matrix(moved, (0, 1, 0), 40 * (name == "B")))
    shot.GetRootLayer().Save()
    first = transfer_stage(tmp_path / "shot.usda")
    assert first.written and {g.status for g in first.garments} == {"bound"}
    before = snapshot(tmp_path)
    again = transfer_stage(tmp_path / "shot.usda")
    assert {g.status for g in again.garments} == {"skipped"} and again.written == []
    assert snapshot(tmp_path) == before


def test_the_overlay_keeps_what_the_stage_reads_from_its_root_layer(tmp_path):
    """A garment asset picked by an expression variable, as versioned pipelines do: with
    ``-o`` the overlay becomes the root layer, so it must carry the variables (and the
    stage metadata beside them) or the garment is gone from the output."""
    case = usdbuild.write_layer_composition(tmp_path)
    os.rename(case.files["shirt"], tmp_path / "shirt_v2.usda")
    layer = Sdf.Layer.FindOrOpen(case.root_layer)
    layer.expressionVariables = {"SHIRT_VERSION": "v2"}
    layer.pseudoRoot.SetInfo("kilogramsPerUnit", 0.001)
    stage = Usd.Stage.Open(layer)
    stage.GetPrimAtPath(case.garments["Shirt"]).GetReferences().SetReferences(
        [Sdf.Reference('`"./shirt_${SHIRT_VERSION}.usda"`')])
    layer.Save()
    out = tmp_path / "out.usda"
    report = transfer_stage(case.root_layer, out)
    assert case.garments["Shirt"] in {g.path for g in report.garments if g.status == "bound"}
    composed = assert_verified(out, case.garments.values(), case.skeleton)
    assert composed.GetMetadata("kilogramsPerUnit") == 0.001


def test_a_save_through_a_symbolic_link_writes_its_target_and_keeps_the_link(tmp_path):
    """``shirt.usda`` as a ``latest`` link to a versioned layer, and the stage itself a link."""
    case = usdbuild.write_layer_composition(tmp_path)
    os.rename(case.files["shirt"], tmp_path / "shirt_v002.usda")
    os.symlink("shirt_v002.usda", case.files["shirt"])
    os.rename(case.root_layer, tmp_path / "shot_v001.usda")
    os.symlink("shot_v001.usda", case.root_layer)
    before = snapshot(tmp_path)
    report = transfer_stage(case.root_layer)
    assert {g.status for g in report.garments} == {"bound"}
    assert os.path.islink(case.files["shirt"]) and os.path.islink(case.root_layer)
    after = snapshot(tmp_path)
    assert after["shirt_v002.usda"] != before["shirt_v002.usda"]
    assert not [name for name in after if name not in before]
    assert_verified(case.root_layer, case.garments.values(), case.skeleton)


@pytest.mark.parametrize("arc", ["internal reference", "inherits", "specializes"])
def test_garments_taking_a_library_mesh_are_bound_on_their_own_paths(tmp_path, arc):
    """One library Mesh outside the SkelRoot (a def, or a class), placed twice: in place
    each use is bound on its own path in the file, and the library prim stays unbound (a
    binding outside a SkelRoot is invalid, and every use would share it)."""
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=())
    library = "/Library/Shirt" if arc == "internal reference" else "/_Shirt"
    if arc == "internal reference":
        UsdGeom.Scope.Define(c.stage, "/Library")
    usdbuild.add_garment(c.stage, library, *usdbuild.garment_geometry(0))
    if arc != "internal reference":
        c.stage.GetPrimAtPath(library).SetSpecifier(Sdf.SpecifierClass)
    UsdGeom.Xform.Define(c.stage, "/Char/Garments")
    uses = ("/Char/Garments/ShirtA", "/Char/Garments/ShirtB")
    for use, moved in zip(uses, ((0, 0, 0), (0, 0.05, 0))):
        prim = c.stage.DefinePrim(use)
        if arc == "internal reference":
            prim.GetReferences().AddInternalReference(library)
        elif arc == "inherits":
            prim.GetInherits().AddInherit(library)
        else:
            prim.GetSpecializes().AddSpecialize(library)
        usdbuild.set_xform(prim, usdbuild.matrix(moved))
    c.stage.GetRootLayer().Save()
    report = transfer_stage(path)
    assert [g.status for g in report.garments] == ["bound", "bound"]
    stage = assert_verified(path, uses, c.skeleton)
    assert not stage.GetPrimAtPath(library).HasAPI(UsdSkel.BindingAPI)
    geom_binds = [UsdSkel.BindingAPI(stage.GetPrimAtPath(u)).GetGeomBindTransformAttr().Get() for u in uses]
    assert geom_binds[0] != geom_binds[1]


def test_a_library_in_a_sublayer_other_shots_share_is_left_alone(tmp_path):
    """The library mesh lives in a sublayer; the garment referencing it is in the shot:
    the binding goes where the reference is, and the library file is not written."""
    library = usdbuild.new_stage(str(tmp_path / "lib.usda"))
    UsdGeom.Scope.Define(library, "/Library")
    usdbuild.add_garment(library, "/Library/Shirt", *usdbuild.garment_geometry(0))
    library.GetRootLayer().Save()
    path = tmp_path / "shot.usda"
    c = usdbuild.make_character(str(path), garments=())
    c.stage.GetRootLayer().subLayerPaths.append("./lib.usda")
    UsdGeom.Xform.Define(c.stage, "/Char/Garments")
    c.stage.DefinePrim("/Char/Garments/Shirt").GetReferences().AddInternalReference("/Library/Shirt")
    c.stage.GetRootLayer().Save()
    before = (tmp_path / "lib.usda").read_bytes()
    report = transfer_stage(path)
    assert [g.status for g in report.garments] == ["bound"] and report.written == [str(path)]
    assert (tmp_path / "lib.usda").read_bytes() == before
    assert_verified(path, ["/Char/Garments/Shirt"], c.skeleton)


def test_overlay_rerun_is_byte_identical(tmp_path):
    src, c = character_with_distractors(tmp_path)
    out = tmp_path / "out.usda"
    transfer_stage(src, out)
    first = out.read_bytes()
    assert transfer_stage(src, out).written == []
    assert out.read_bytes() == first
    report = transfer_stage(out)
    assert [g.status for g in report.garments] == ["skipped"]
    assert out.read_bytes() == first


def test_overlay_written_even_when_nothing_to_bind(tmp_path):
    path = tmp_path / "char.usda"
    usdbuild.make_character(str(path), garments=())
    out = tmp_path / "out.usda"
    report = transfer_stage(path, out)
    assert report.garments == [] and out.exists()


@pytest.mark.parametrize("overlay", [False, True])
def test_dry_run_writes_nothing(tmp_path, overlay):
    src, c = character_with_distractors(tmp_path)
    before = snapshot(tmp_path)
    report = transfer_stage(src, tmp_path / "out.usda" if overlay else None, dry_run=True,
                            report=tmp_path / "r.json")
    assert [g.status for g in report.garments] == ["dry-run"]
    after = snapshot(tmp_path)
    assert after.pop("r.json") and after == before


def test_on_existing_overwrite_and_report(tmp_path):
    src, c = character_with_distractors(tmp_path)
    transfer_stage(src)
    report = transfer_stage(src, on_existing="overwrite", cli_overrides={"max_influences": 2},
                            report=tmp_path / "r.json")
    data = json.loads((tmp_path / "r.json").read_text())
    g = data["garments"][0]
    assert g["status"] == "bound" and g["influences"] == 2
    assert g["sources"]["max_influences"] == "cli" and g["settings"]["max_influences"] == 2
    assert g["matched"] + g["inpainted"] + g["fallback"] == g["points"]
    assert data["ok"] and report.ok
    stage = assert_verified(src, c.garments, c.skeleton)
    api = UsdSkel.BindingAPI(stage.GetPrimAtPath(c.garments[0]))
    assert api.GetJointWeightsPrimvar().GetElementSize() == 2


def _animate(stage, skeleton, joint, degrees, time=10):
    """UsdSkel.Animation rotating ``joint`` by ``degrees`` about z at ``time``."""
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(skeleton))
    rest = np.asarray(skel.GetRestTransformsAttr().Get())
    anim = UsdSkel.Animation.Define(stage, f"{skeleton}/Anim")
    anim.CreateJointsAttr(Vt.TokenArray(list(usdbuild.JOINTS)))
    anim.CreateTranslationsAttr(Vt.Vec3fArray.FromNumpy(rest[:, 3, :3].astype(np.float32)))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * len(rest)))
    rot = anim.CreateRotationsAttr()
    quats = [Gf.Quatf(1)] * len(rest)
    rot.Set(Vt.QuatfArray(quats), 0)
    quats[joint] = Gf.Quatf(Gf.Rotation(Gf.Vec3d(0, 0, 1), degrees).GetQuat())
    rot.Set(Vt.QuatfArray(quats), time)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])


def _skinned(stage, root, path, time):
    cache = UsdSkel.Cache()
    skel_root = UsdSkel.Root(stage.GetPrimAtPath(root))
    cache.Populate(skel_root, Usd.TraverseInstanceProxies())
    query = cache.GetSkinningQuery(stage.GetPrimAtPath(path))
    skel_query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root}/Skel")))
    points = UsdGeom.Mesh(stage.GetPrimAtPath(path)).GetPointsAttr().Get()
    assert query.ComputeSkinnedPoints(skel_query.ComputeSkinningTransforms(time), points, time)
    return np.asarray(points, float)


def test_posed_garment_follows_body(tmp_path):
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt",))
    _animate(c.stage, c.skeleton, usdbuild.JOINTS.index("Hips/Spine/Chest"), 35)
    c.stage.GetRootLayer().Save()
    out = tmp_path / "out.usda"
    transfer_stage(path, out)
    stage = Usd.Stage.Open(str(out))
    rest = [_skinned(stage, c.root, p, Usd.TimeCode(0)) for p in (c.bodies[0], c.garments[0])]
    posed = [_skinned(stage, c.root, p, Usd.TimeCode(10)) for p in (c.bodies[0], c.garments[0])]
    assert np.abs(posed[0] - rest[0]).max() > 0.1              # the pose really moves the body
    dist, nearest = cKDTree(rest[0]).query(rest[1])
    near = dist < 0.08                          # body vertices are ~0.08 apart
    assert near.sum() > len(near) // 3
    # A garment point near the body stays as near to the same body point when posed.
    gap_rest = np.linalg.norm(rest[1] - rest[0][nearest], axis=1)
    gap_posed = np.linalg.norm(posed[1] - posed[0][nearest], axis=1)
    change = np.abs(gap_posed - gap_rest)[near]
    assert change.max() < 0.02, change.max()


def test_quality_and_pictures(tmp_path):
    path = tmp_path / "char.usda"
    usdbuild.make_character(str(path))
    report = transfer_stage(path, tmp_path / "out.usda", quality=True, report_dir=tmp_path / "rd")
    quality = report.garments[0].quality
    assert quality is not None and "follow" in quality
    assert {"closest_point", "plain"} <= set(quality)
    data = json.loads((tmp_path / "rd" / "report.json").read_text())
    assert data["garments"][0]["quality"] == json.loads(json.dumps(quality))
    pytest.importorskip("matplotlib")
    assert (tmp_path / "rd" / "Char_Garments_Shirt.png").is_file()


def test_truth_adds_the_error_against_reference_weights(tmp_path):
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path))
    first = tmp_path / "first.usda"
    transfer_stage(path, first)
    stage = Usd.Stage.Open(str(first))
    garment = c.garments[0]
    joints = list(UsdSkel.Skeleton(stage.GetPrimAtPath(c.skeleton)).GetJointsAttr().Get())
    api = UsdSkel.BindingAPI(stage.GetPrimAtPath(garment))
    K = api.GetJointWeightsPrimvar().GetElementSize()
    idx = np.asarray(api.GetJointIndicesPrimvar().Get()).reshape(-1, K)
    w = np.asarray(api.GetJointWeightsPrimvar().Get()).reshape(-1, K)
    dense = np.zeros((len(idx), len(joints)))
    np.add.at(dense, (np.repeat(np.arange(len(idx)), K), idx.ravel()), w.ravel())
    np.savez(tmp_path / "truth.npz", joints=np.array(joints[::-1]), **{garment: dense[:, ::-1]})
    report = transfer_stage(path, tmp_path / "second.usda", truth=tmp_path / "truth.npz")
    quality = report.garments[0].quality
    assert quality["error"] < 1e-6 and quality["closest_point"]["error"] >= 0
