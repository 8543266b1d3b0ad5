"""Broken input as tiny stages: exit 1, one line naming the prim, no file touched, both modes."""

import numpy as np
import pytest
from pxr import Sdf, UsdGeom, UsdSkel, Vt

import usdbuild
from test_pipeline import snapshot
from usd_skin_transfer.cli import main

MODES = pytest.mark.parametrize("overlay", [False, True], ids=["in-place", "overlay"])


def _garment(stage):
    return UsdGeom.Mesh(stage.GetPrimAtPath("/Char/Garments/Shirt"))


def _body(stage):
    return UsdSkel.BindingAPI(stage.GetPrimAtPath("/Char/Body/Torso"))


def _poke_point(stage, row, column, value):
    attr = _garment(stage).GetPointsAttr()
    P = np.asarray(attr.Get(), np.float32).copy()
    P[row, column] = value
    attr.Set(Vt.Vec3fArray.FromNumpy(P))
    return "/Char/Garments/Shirt"


def nan_points(stage):
    return _poke_point(stage, 3, slice(None), np.nan)


def infinite_points(stage):
    return _poke_point(stage, 0, 1, np.inf)


def face_index_out_of_range(stage):
    attr = _garment(stage).GetFaceVertexIndicesAttr()
    idx = np.asarray(attr.Get()).copy()
    idx[5] = 10_000
    attr.Set(Vt.IntArray.FromNumpy(idx))
    return "/Char/Garments/Shirt"


def counts_do_not_add_up(stage):
    attr = _garment(stage).GetFaceVertexCountsAttr()
    counts = np.asarray(attr.Get()).copy()
    counts[0] += 1
    attr.Set(Vt.IntArray.FromNumpy(counts))
    return "/Char/Garments/Shirt"


def body_joint_index_outside_skeleton(stage):
    pv = _body(stage).GetJointIndicesPrimvar()
    idx = np.asarray(pv.Get()).copy()
    idx[7] = 99
    pv.Set(Vt.IntArray.FromNumpy(idx))
    return "/Char/Body/Torso"


def body_weights_wrong_length(stage):
    pv = _body(stage).GetJointWeightsPrimvar()
    w = np.asarray(pv.Get())[:-4]
    pv.Set(Vt.FloatArray.FromNumpy(w))
    return "/Char/Body/Torso"


def body_skeleton_target_missing(stage):
    _body(stage).GetSkeletonRel().SetTargets([Sdf.Path("/Char/NoSuchSkeleton")])
    return "/Char/Garments/Shirt"


def body_without_any_weight(stage):
    pv = _body(stage).GetJointWeightsPrimvar()
    pv.Set(Vt.FloatArray.FromNumpy(np.zeros(len(pv.Get()), np.float32)))
    return "/Char/Body/Torso"


def body_without_any_triangle(stage):
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Char/Body/Torso"))
    mesh.CreateHoleIndicesAttr(Vt.IntArray(list(range(len(mesh.GetFaceVertexCountsAttr().Get())))))
    return "/Char/Body/Torso"


BROKEN = [nan_points, infinite_points, face_index_out_of_range, counts_do_not_add_up,
          body_joint_index_outside_skeleton, body_weights_wrong_length, body_skeleton_target_missing,
          body_without_any_weight, body_without_any_triangle]


@MODES
@pytest.mark.parametrize("break_it", BROKEN, ids=[f.__name__ for f in BROKEN])
def test_broken_input_is_refused_and_nothing_written(tmp_path, capsys, overlay, break_it):
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt", "Coat"))
    prim = break_it(c.stage)
    c.stage.GetRootLayer().Save()
    before = snapshot(tmp_path)
    out = tmp_path / "out.usda"
    argv = [str(path)] + (["-o", str(out)] if overlay else [])
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if line.startswith("usdskintransfer: error:")]
    assert len(errors) == 1 and f"<{prim}>" in errors[0], err
    assert "Traceback" not in "\n".join(err)
    assert snapshot(tmp_path) == before
    assert not out.exists()


def test_usd_warnings_do_not_reach_stderr(tmp_path, capfd):
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path))
    body_weights_wrong_length(c.stage)
    c.stage.GetRootLayer().Save()
    assert main([str(path), "-o", str(tmp_path / "out.usda")]) == 1
    err = capfd.readouterr().err
    assert "Warning: in" not in err and err.count("usdskintransfer: error:") == 1


def test_a_body_with_unweighted_points_binds_every_garment_validly(tmp_path):
    from usd_skin_transfer import transfer_stage

    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt", "Coat"))
    pv = _body(c.stage).GetJointWeightsPrimvar()
    k = pv.GetElementSize()
    w = np.asarray(pv.Get(), np.float32).reshape(-1, k).copy()
    w[: len(w) // 2] = 0.0  # half the torso unpainted, under both garments
    pv.Set(Vt.FloatArray.FromNumpy(w.ravel()))
    c.stage.GetRootLayer().Save()
    report = transfer_stage(path, tmp_path / "out.usda")
    assert [g.status for g in report.garments] == ["bound", "bound"]
    assert all(g.verification == [] for g in report.garments)  # UsdSkel's own skinning and UsdValidation


def test_a_body_mesh_with_no_weight_beside_a_painted_one_binds_and_is_named(tmp_path, caplog):
    from usd_skin_transfer import transfer_stage

    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt",), split_body=True)
    pv = UsdSkel.BindingAPI(c.stage.GetPrimAtPath("/Char/Body/Arms")).GetJointWeightsPrimvar()
    pv.Set(Vt.FloatArray.FromNumpy(np.zeros(len(pv.Get()), np.float32)))
    c.stage.GetRootLayer().Save()
    with caplog.at_level("WARNING", logger="usd_skin_transfer"):
        report = transfer_stage(path, tmp_path / "out.usda")
    assert [(g.status, g.verification) for g in report.garments] == [("bound", [])]
    assert any(r.getMessage().startswith("</Char/Body/Arms>: ") and "have no weight" in r.getMessage()
               for r in caplog.records)
    assert not any("</Char/Body/Torso>: " in r.getMessage() for r in caplog.records)
