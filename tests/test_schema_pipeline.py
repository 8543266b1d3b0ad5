"""SkinTransferAPI values change what transfer_stage writes, as documented."""

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt

import usdbuild
from usd_skin_transfer import __version__, transfer_stage


def _character(tmp_path, **kw):
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), **kw)
    return path, c


def _edit(path, fn):
    stage = Usd.Stage.Open(str(path))
    fn(stage)
    stage.GetRootLayer().Save()
    # Later opens in this process must read the file, not this cached layer.
    del stage


def _influences(out, garment):
    stage = Usd.Stage.Open(str(out))
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath(garment))
    indices = np.asarray(binding.GetJointIndicesPrimvar().Get())
    weights = np.asarray(binding.GetJointWeightsPrimvar().Get())
    size = binding.GetJointWeightsPrimvar().GetElementSize()
    return indices.reshape(-1, size), weights.reshape(-1, size), stage


def test_excluded_garment_is_untouched(tmp_path):
    path, c = _character(tmp_path, garments=("Shirt", "Cape"))
    _edit(path, lambda s: s.GetPrimAtPath("/Char/Garments/Cape").CreateAttribute(
        "skinTransfer:exclude", Sdf.ValueTypeNames.Bool).Set(True))
    out = tmp_path / "out.usda"
    report = transfer_stage(path, out)
    assert {g.path: g.status for g in report.garments} == {
        "/Char/Garments/Shirt": "bound", "/Char/Garments/Cape": "excluded"}
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert layer.GetPrimAtPath("/Char/Garments/Cape") is None
    assert layer.GetPrimAtPath("/Char/Garments/Shirt") is not None


def test_inpaint_mask_forces_exactly_those_points(tmp_path):
    path, c = _character(tmp_path)
    garment = c.garments[0]
    stage = Usd.Stage.Open(str(path))
    n = len(UsdGeom.Mesh(stage.GetPrimAtPath(garment)).GetPointsAttr().Get())
    del stage
    mask = np.zeros(n, np.float32)
    mask[: n // 4] = 1.0

    def author(s):
        pv = UsdGeom.PrimvarsAPI(s.GetPrimAtPath(garment)).CreatePrimvar(
            "skinTransfer:inpaintMask", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
        pv.Set(Vt.FloatArray.FromNumpy(mask))

    _edit(path, author)
    report = transfer_stage(path, tmp_path / "out.usda", report=tmp_path / "r.json")
    g = report.garments[0]
    assert g.masked == n // 4
    assert g.matched == n - n // 4  # this tight garment matches everywhere else


def test_source_relationship_wins_over_discovery(tmp_path):
    path, c = _character(tmp_path, garments=("Shirt",), split_body=True)
    torso, arms = c.bodies
    _edit(path, lambda s: s.GetPrimAtPath(c.garments[0]).CreateRelationship(
        "skinTransfer:source").SetTargets([Sdf.Path(arms)]))
    only_arms = transfer_stage(path, tmp_path / "a.usda", bodies=[arms])
    by_schema = transfer_stage(path, tmp_path / "b.usda")
    both = transfer_stage(path, tmp_path / "c.usda")  # noqa: F841 (discovery would use both)
    ia, wa, _ = _influences(tmp_path / "a.usda", c.garments[0])
    ib, wb, _ = _influences(tmp_path / "b.usda", c.garments[0])
    assert np.array_equal(ia, ib) and np.allclose(wa, wb)
    assert only_arms.garments[0].matched == by_schema.garments[0].matched


def test_schema_values_reach_the_binding_with_provenance(tmp_path):
    path, c = _character(tmp_path, garments=("Shirt", "Coat"))

    def author(s):
        group = s.GetPrimAtPath("/Char/Garments")
        group.CreateAttribute("skinTransfer:maxInfluences", Sdf.ValueTypeNames.Int).Set(2)
        shirt = s.GetPrimAtPath("/Char/Garments/Shirt")
        shirt.CreateAttribute("skinTransfer:maxInfluences", Sdf.ValueTypeNames.Int).Set(3)

    _edit(path, author)
    out = tmp_path / "out.usda"
    report = transfer_stage(path, out, cli_overrides={"max_influences": 1, "max_angle": 40.0})
    sources = {g.path: g.sources for g in report.garments}
    assert sources["/Char/Garments/Shirt"]["max_influences"] == "prim"
    assert sources["/Char/Garments/Coat"]["max_influences"] == "inherited:/Char/Garments"
    assert sources["/Char/Garments/Coat"]["max_angle"] == "cli"
    assert sources["/Char/Garments/Coat"]["max_distance_ratio"] == "default"
    shirt_idx, _, stage = _influences(out, "/Char/Garments/Shirt")
    coat_idx, _, _ = _influences(out, "/Char/Garments/Coat")
    assert shirt_idx.shape[1] == 3 and coat_idx.shape[1] == 2
    data = stage.GetPrimAtPath("/Char/Garments/Coat").GetCustomDataByKey("usdSkinTransfer")
    assert data["version"] == __version__
    assert data["settings"]["max_influences"] == 2 and data["settings"]["max_angle"] == 40.0
