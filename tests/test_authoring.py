"""authoring + verification on hand-made arrays (no transfer involved)."""

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdSkel

import usdbuild
from usd_skin_transfer.errors import AuthoringError
from usd_skin_transfer.usd import authoring, verification
from usd_skin_transfer.usd.overlay import create_overlay

K = 4


def _binding(stage, path, skeleton, *, geom_bind=None, weights=None):
    """A binding with smooth weights computed from the garment's skeleton-space points."""
    prim = stage.GetPrimAtPath(path)
    t = Usd.TimeCode.Default()
    skel = stage.GetPrimAtPath(skeleton)
    g = np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t)
                   * UsdGeom.Xformable(skel).ComputeLocalToWorldTransform(t).GetInverse())
    local = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(), float)
    ji, jw = usdbuild.smooth_weights(usdbuild.transform(local, g), k=K)
    # Reverse each row so authoring has to sort.
    ji, jw = ji[:, ::-1], jw[:, ::-1] if weights is None else weights
    return authoring.GarmentBinding(path, skeleton, usdbuild.JOINTS, ji, jw,
                                    g if geom_bind is None else geom_bind, "classicLinear",
                                    {"version": "test", "settings": {"max_angle": 30.0}})


def _layer_of(layer_path):
    return Sdf.Layer.FindOrOpen(layer_path)


@pytest.fixture
def case(tmp_path):
    return usdbuild.write_layer_composition(tmp_path)


def test_in_place_goes_to_each_defining_layer(case):
    stage = Usd.Stage.Open(case.root_layer)
    expected = {"Pants": "pants", "Shirt": "shirt", "Hat": "hat", "Jacket": "jacket"}
    for name, path in case.garments.items():
        done = authoring.author_binding(stage, _binding(stage, path, case.skeleton))
        assert done.layer == _layer_of(case.files[expected[name]]).identifier
        # The shot's SkelRoot carries the API + skel:skeleton: inherited, nothing else touched.
        assert done.skeleton_layer is None or name == "Pants"
        assert authoring.shadowing_problems(stage, done, case.skeleton) == []
    found = verification.verify_garments(stage, {p: case.skeleton for p in case.garments.values()})
    assert found.ok, found.findings
    assert not _layer_of(case.files["body"]).dirty


def test_referenced_layer_gets_attributes_at_its_own_path(case):
    stage = Usd.Stage.Open(case.root_layer)
    authoring.author_binding(stage, _binding(stage, case.garments["Hat"], case.skeleton))
    spec = _layer_of(case.files["hat"]).GetPrimAtPath("/HatAsset/Hat")
    assert "primvars:skel:jointIndices" in spec.attributes
    attr = spec.attributes["primvars:skel:jointWeights"]
    assert attr.GetInfo("elementSize") == K and attr.GetInfo("interpolation") == "vertex"
    assert attr.typeName == Sdf.ValueTypeNames.FloatArray
    assert spec.attributes["primvars:skel:jointIndices"].typeName == Sdf.ValueTypeNames.IntArray
    assert spec.customData["usdSkinTransfer"]["settings"]["max_angle"] == 30.0


def test_skeleton_goes_to_introducing_layer_without_inheritance(case):
    shot = _layer_of(case.files["shot"])
    shot.GetPrimAtPath("/Char").SetInfo("apiSchemas", Sdf.TokenListOp())
    del shot.GetPrimAtPath("/Char").properties["skel:skeleton"]
    stage = Usd.Stage.Open(shot)
    done = authoring.author_binding(stage, _binding(stage, case.garments["Shirt"], case.skeleton))
    assert done.skeleton_layer == shot.identifier
    assert done.layers == (_layer_of(case.files["shirt"]).identifier, shot.identifier)
    assert authoring.shadowing_problems(stage, done, case.skeleton) == []
    shot.Reload(force=True)


def test_influences_sorted_descending(tmp_path):
    c = usdbuild.make_character()
    done = authoring.author_binding(c.stage, _binding(c.stage, c.garments[0], c.skeleton))
    api = UsdSkel.BindingAPI(c.stage.GetPrimAtPath(done.path))
    w = np.asarray(api.GetJointWeightsAttr().Get()).reshape(-1, K)
    assert np.all(np.diff(w, axis=1) <= 0)
    assert list(api.GetJointsAttr().Get()) == list(usdbuild.JOINTS)
    assert api.GetSkinningMethodAttr().Get() == "classicLinear"


def test_stronger_explicit_api_list_is_reported(case):
    stage = Usd.Stage.Open(case.root_layer)
    path = case.garments["Shirt"]
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        stage.GetPrimAtPath(path).SetMetadata("apiSchemas", Sdf.TokenListOp.CreateExplicit([]))
    done = authoring.author_binding(stage, _binding(stage, path, case.skeleton))
    problems = authoring.shadowing_problems(stage, done, case.skeleton)
    assert any("SkelBindingAPI removed" in p for p in problems)
    assert problems[0].startswith(f"<{path}>: ")
    _layer_of(case.files["shirt"]).Reload(force=True)


def test_unmappable_garment_raises():
    stage = usdbuild.new_stage()
    UsdSkel.Root.Define(stage, "/Char")
    usdbuild.define_skeleton(stage, "/Char/Skel")
    stage.OverridePrim("/Char/Ghost")
    binding = authoring.GarmentBinding("/Char/Ghost", "/Char/Skel", usdbuild.JOINTS,
                                       np.zeros((1, 1), int), np.ones((1, 1)), np.eye(4),
                                       "classicLinear", {})
    with pytest.raises(AuthoringError, match="^</Char/Ghost>: "):
        authoring.author_binding(stage, binding)


def test_overlay_layer_metadata_and_relative_sublayer(tmp_path):
    src = tmp_path / "in" / "char.usda"
    src.parent.mkdir()
    usdbuild.make_character(str(src))
    layer = Sdf.Layer.FindOrOpen(str(src))
    layer.timeCodesPerSecond = 30
    layer.Save()
    out = tmp_path / "out" / "char.skin.usda"
    out.parent.mkdir()
    overlay = create_overlay(str(src), str(out))
    assert list(overlay.subLayerPaths) == ["../in/char.usda"]
    assert overlay.defaultPrim == "Char" and overlay.timeCodesPerSecond == 30
    assert overlay.pseudoRoot.GetInfo("upAxis") == "Y"
    assert overlay.pseudoRoot.GetInfo("metersPerUnit") == 1.0
    assert not out.exists()
    assert Usd.Stage.Open(overlay).GetPrimAtPath("/Char/Skel")


# --------------------------------------------------------------------------- verification


def test_verification_catches_wrong_geom_bind():
    c = usdbuild.make_character(garments={"Coat": (0.0, 0.2, 0.0)})
    authoring.author_binding(c.stage, _binding(c.stage, c.garments[0], c.skeleton,
                                               geom_bind=np.eye(4)))
    found = verification.verify_garments(c.stage, {c.garments[0]: c.skeleton})
    assert [f.check for f in found.findings] == ["bind-pose"]


def test_verification_catches_bad_weight_sums():
    c = usdbuild.make_character()
    b = _binding(c.stage, c.garments[0], c.skeleton)
    b = authoring.GarmentBinding(**{**b.__dict__, "weights": b.weights * 0.5})
    authoring.author_binding(c.stage, b)
    found = verification.verify_garments(c.stage, {c.garments[0]: c.skeleton})
    assert [f.check for f in found.findings] == ["influences"]
    assert "not summing to 1" in found.findings[0].message


def test_verification_catches_garment_outside_skelroot():
    c = usdbuild.make_character()
    usdbuild.add_garment(c.stage, "/Loose", *usdbuild.garment_geometry())
    authoring.author_binding(c.stage, _binding(c.stage, "/Loose", c.skeleton))
    found = verification.verify_garments(c.stage, {"/Loose": c.skeleton})
    checks = {f.check for f in found.findings}
    assert "cache" in checks
    assert any(ch.startswith("validation:") for ch in checks)
