"""Awkward garments as tiny stages: each gets a valid, verified binding."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt

import usdbuild
from messy_meshes import DEFECTS, messy_garment
from test_pipeline import assert_verified
from usd_skin_transfer import transfer_stage
from usd_skin_transfer.cli import main

SKEL = "/Char/Skel"
GARMENT = "/Char/Garments/Piece"


def _triangles(counts, indices):
    """Quads of a usdbuild tube as triangles: (m,3)."""
    out, at = [], 0
    for c in counts:
        poly = indices[at:at + c]
        out += [[poly[0], poly[k], poly[k + 1]] for k in range(1, c - 1)]
        at += c
    return np.array(out)


def _tube(index=0, start=(0, 1.0, 0), end=(0, 1.45, 0), radius=None, n_around=16, n_rings=5):
    radius = 0.17 + 0.01 * index if radius is None else radius
    P, counts, indices = usdbuild.tube(start, end, radius, n_around=n_around, n_rings=n_rings)
    return np.asarray(P, float), np.asarray(counts), np.asarray(indices)


def unreferenced_points():
    P, c, i = _tube()
    return np.vstack([P, [[0.5, 1.2, 0.0], [0.0, 3.0, 0.0]]]), c, i


def duplicated_points():
    P, c, i = _tube()
    return np.vstack([P, P[:8]]), c, i


def degenerate_faces():
    P, c, i = _tube()
    P = P.copy()
    P[1] = P[0] + 1e-9  # a sliver
    return P, np.concatenate([c, [3, 3]]), np.concatenate([i, [0, 0, 1, 2, 2, 2]])


def non_manifold_edge():
    P, c, i = _tube()
    fin = P[i[0]] + [0.0, 0.0, 0.05]
    n = len(P)
    return np.vstack([P, [fin]]), np.concatenate([c, [3]]), np.concatenate([i, [i[0], i[1], n]])


def mixed_polygons():
    P, c, i = _tube()
    T = _triangles(c, i)
    tris, quads = T[: len(T) // 2], i.reshape(-1, 4)[len(T) // 4:]
    pentagon = [quads[0][0], quads[0][1], quads[0][2], quads[0][3]]
    counts = [3] * len(tris) + [4] * (len(quads) - 1) + [5]
    centre = len(P)
    P = np.vstack([P, P[pentagon].mean(axis=0)])
    indices = list(tris.ravel()) + list(quads[1:].ravel()) + pentagon[:3] + [centre, pentagon[3]]
    return P, np.array(counts), np.array(indices)


def half_flipped():
    P, c, i = _tube()
    q = i.reshape(-1, 4).copy()
    q[::2] = q[::2, ::-1]
    return P, c, q.ravel()


def tiny_button():
    P, c, i = _tube(radius=0.002, start=(0.0, 1.2, 0.17), end=(0.0, 1.202, 0.17), n_around=6, n_rings=2)
    return P, c, i


def huge_cape():
    return _tube(radius=1.5, start=(0, -1.0, 0), end=(0, 3.0, 0), n_around=24, n_rings=8)


def with_floating_piece():
    P, c, i = _tube()
    B, bc, bi = _tube(radius=0.01, start=(0.3, 1.2, 0.0), end=(0.3, 1.21, 0.0), n_around=6, n_rings=2)
    return np.vstack([P, B]), np.concatenate([c, bc]), np.concatenate([i, bi + len(P)])


def flared_collar():
    P, c, i = _tube()
    r = np.linspace(0.19, 0.30, 3)
    th = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    R, TH = np.meshgrid(r, th, indexing="ij")
    ring = np.stack([R * np.cos(TH), np.full_like(R, 1.47), R * np.sin(TH)], -1).reshape(-1, 3)
    quads = [[a * 16 + j, a * 16 + (j + 1) % 16, (a + 1) * 16 + (j + 1) % 16, (a + 1) * 16 + j]
             for a in range(2) for j in range(16)]
    return (np.vstack([P, ring]), np.concatenate([c, [4] * len(quads)]),
            np.concatenate([i, np.array(quads).ravel() + len(P)]))


CASES = [unreferenced_points, duplicated_points, degenerate_faces, non_manifold_edge, mixed_polygons,
         half_flipped, tiny_button, huge_cape, with_floating_piece, flared_collar]


@pytest.mark.parametrize("make", CASES, ids=[f.__name__ for f in CASES])
def test_awkward_garment_gets_a_valid_binding(tmp_path, make):
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=())
    P, counts, indices = make()
    usdbuild.add_garment(c.stage, GARMENT, P, counts, indices, skeleton=SKEL)
    c.stage.GetRootLayer().Save()
    out = tmp_path / "out.usda"
    report = transfer_stage(path, out)
    assert [g.status for g in report.garments] == ["bound"]
    stage = assert_verified(out, (GARMENT,), SKEL)
    weights = np.asarray(UsdSkel.BindingAPI(stage.GetPrimAtPath(GARMENT)).GetJointWeightsPrimvar().Get())
    K = report.garments[0].influences
    assert weights.size == len(P) * K
    assert np.allclose(weights.reshape(len(P), K).sum(axis=1), 1, atol=1e-5)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1), defects=st.lists(st.sampled_from(DEFECTS), min_size=1, max_size=4),
       unpainted=st.booleans())
def test_messy_garments_on_a_stage_get_a_verified_binding(tmp_path_factory, seed, defects, unpainted):
    # The property tests' messy meshes, through the stage: UsdSkel's own skinning and
    # UsdValidation pass on what is written, whatever the mesh (and the body) looks like.
    tmp_path = tmp_path_factory.mktemp("messy")
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=())
    if unpainted:  # a band of the torso no one painted
        pv = UsdSkel.BindingAPI(c.stage.GetPrimAtPath(c.bodies[0])).GetJointWeightsPrimvar()
        w = np.asarray(pv.Get(), np.float32).reshape(72, -1).copy()
        w[24:48] = 0.0
        pv.Set(Vt.FloatArray.FromNumpy(w.ravel()))
    V, F = messy_garment(seed, defects)
    V = V * [0.9, 0.6, 0.9] + [0.0, 0.9, 0.0]  # the tube around the torso
    usdbuild.add_garment(c.stage, GARMENT, V, np.full(len(F), 3), F.ravel(), skeleton=SKEL)
    c.stage.GetRootLayer().Save()
    out = tmp_path / "out.usda"
    report = transfer_stage(path, out)
    assert [g.status for g in report.garments] == ["bound"]
    assert_verified(out, (GARMENT,), SKEL)


def _transformed_copy(src, dst, scale=1.0, offset=(0.0, 0.0, 0.0)):
    """The same character authored in other units (× ``scale``) and far from the origin
    (+ ``offset``): points, bind transforms and the root joints' rest transforms."""
    offset = np.asarray(offset, np.float64)
    layer = Sdf.Layer.FindOrOpen(str(src))
    copy = Sdf.Layer.CreateNew(str(dst))
    copy.TransferContent(layer)
    stage = Usd.Stage.Open(copy)
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            attr = UsdGeom.Mesh(prim).GetPointsAttr()
            moved = np.asarray(attr.Get(), np.float64) * scale + offset
            attr.Set(Vt.Vec3fArray.FromNumpy(moved.astype(np.float32)))
        if prim.IsA(UsdSkel.Skeleton):
            skel = UsdSkel.Skeleton(prim)
            roots = np.array(["/" not in str(j) for j in skel.GetJointsAttr().Get()])
            for attr, moved in ((skel.GetBindTransformsAttr(), slice(None)),
                                (skel.GetRestTransformsAttr(), roots)):
                M = np.asarray(attr.Get(), np.float64).copy()
                M[:, 3, :3] *= scale
                M[moved, 3, :3] += offset
                attr.Set(Vt.Matrix4dArray.FromNumpy(M))
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.GetStageMetersPerUnit(stage) / scale)
    copy.Save()


def _weights(out, garment):
    stage = Usd.Stage.Open(str(out))
    return np.asarray(UsdSkel.BindingAPI(stage.GetPrimAtPath(garment)).GetJointWeightsPrimvar().Get())


def test_centimetres_and_metres_give_the_same_weights(tmp_path):
    path = tmp_path / "m.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt",))
    P, counts, indices = flared_collar()
    usdbuild.add_garment(c.stage, GARMENT, P, counts, indices, skeleton=SKEL)
    c.stage.GetRootLayer().Save()
    _transformed_copy(path, tmp_path / "cm.usda", scale=100.0)
    unset = Sdf.Layer.FindOrOpen(str(tmp_path / "cm.usda"))
    unset.Export(str(tmp_path / "cm_unset.usda"))
    bare = Sdf.Layer.FindOrOpen(str(tmp_path / "cm_unset.usda"))
    bare.ClearCustomLayerData()
    bare.pseudoRoot.ClearInfo("metersPerUnit")
    bare.Save()
    transfer_stage(path, tmp_path / "m.out.usda")
    for name in ("cm", "cm_unset"):
        transfer_stage(tmp_path / f"{name}.usda", tmp_path / f"{name}.out.usda")
        for garment in (c.garments[0], GARMENT):
            assert np.abs(_weights(tmp_path / "m.out.usda", garment)
                          - _weights(tmp_path / f"{name}.out.usda", garment)).max() < 1e-6


@pytest.mark.parametrize("offset", [1e3, 1e4])
def test_a_character_far_from_the_origin_binds_and_verifies(tmp_path, offset):
    """UsdSkel skins in single precision: 10⁴ units out, its rounding is a millimetre,
    which the bind-pose check must not take for a wrong geomBindTransform."""
    path = tmp_path / "here.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt",))
    P, counts, indices = flared_collar()
    usdbuild.add_garment(c.stage, GARMENT, P, counts, indices, skeleton=SKEL)
    c.stage.GetRootLayer().Save()
    _transformed_copy(path, tmp_path / "far.usda", offset=(offset, 0.3 * offset, -0.7 * offset))
    transfer_stage(path, tmp_path / "here.out.usda")
    report = transfer_stage(tmp_path / "far.usda", tmp_path / "far.out.usda")
    assert [g.status for g in report.garments] == ["bound", "bound"]
    assert_verified(tmp_path / "far.out.usda", (c.garments[0], GARMENT), SKEL)
    for garment in (c.garments[0], GARMENT):
        # The points themselves are rounded to float32 out there, so only nearly the same.
        assert np.abs(_weights(tmp_path / "here.out.usda", garment)
                      - _weights(tmp_path / "far.out.usda", garment)).max() < 0.05


def test_a_garment_left_far_from_its_body_is_bound_and_verifies_with_a_warning(tmp_path, caplog):
    """A prop parked 10⁵ units away under the SkelRoot: detached, every point the same row."""
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=())
    P, counts, indices = usdbuild.garment_geometry()
    usdbuild.add_garment(c.stage, GARMENT, P + [1e5, 0, 0], counts, indices, skeleton=SKEL)
    c.stage.GetRootLayer().Save()
    with caplog.at_level("WARNING", logger="usd_skin_transfer"):
        report = transfer_stage(path, tmp_path / "out.usda")
    assert [(g.status, g.matched) for g in report.garments] == [("bound", 0)]
    assert f"<{GARMENT}>: lies " in caplog.text and "is it on this character" in caplog.text
    assert_verified(tmp_path / "out.usda", (GARMENT,), SKEL)
    weights = _weights(tmp_path / "out.usda", GARMENT).reshape(len(P), -1)
    assert np.all(weights == weights[0])


def test_a_garment_placed_only_by_time_samples_is_bound_where_it_stands_at_rest(tmp_path):
    """A transform keyed from frame 1 with no default value has none at ``Default``."""
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt",))
    prim = c.stage.GetPrimAtPath(c.garments[0])
    points = UsdGeom.Mesh(prim).GetPointsAttr()
    points.Set(Vt.Vec3fArray.FromNumpy(np.asarray(points.Get(), np.float32) - [0, 0, 0.3]))
    move = UsdGeom.Xformable(prim).AddTranslateOp(opSuffix="keyed")
    for frame in (1, 2, 3):
        move.Set((0.0, 0.0, 0.3 + 0.1 * (frame - 1)), frame)
    c.stage.GetRootLayer().Save()
    report = transfer_stage(path, tmp_path / "out.usda")
    assert report.garments[0].matched == len(np.asarray(points.Get()))
    stage = assert_verified(tmp_path / "out.usda", c.garments, SKEL)
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath(c.garments[0]))
    assert np.allclose(binding.GetGeomBindTransformAttr().Get().ExtractTranslation(), (0, 0, 0.3))


def test_a_garment_asset_in_other_units_than_its_body_is_bound_with_a_warning(tmp_path, caplog):
    """USD does not convert units across layers: a centimetre shirt asset in a metre character."""
    case = usdbuild.write_layer_composition(tmp_path)
    asset = Usd.Stage.Open(case.files["shirt"])
    UsdGeom.SetStageMetersPerUnit(asset, 0.01)
    asset.GetRootLayer().Save()
    with caplog.at_level("WARNING", logger="usd_skin_transfer"):
        transfer_stage(case.root_layer, tmp_path / "out.usda")
    shirt = case.garments["Shirt"]
    assert f"<{shirt}>: its layer is in 0.01 m per unit and its body's in 1" in caplog.text
    assert [r for r in caplog.records if "m per unit" in r.getMessage()] == \
        [r for r in caplog.records if f"<{shirt}>" in r.getMessage() and "m per unit" in r.getMessage()]


def test_points_with_a_rest_default_beside_a_cache_are_read_at_rest_under_a_keyed_ancestor(tmp_path):
    """The ancestor's transform is read at its first key; the points keep their default."""
    path = tmp_path / "char.usda"
    stage = usdbuild.new_stage(str(path))
    world = UsdGeom.Xform.Define(stage, "/World").AddTranslateOp()
    world.Set((0.0, 0.0, 0.0), 1)
    world.Set((5.0, 0.0, 0.0), 100)
    c = usdbuild.make_character(stage, root="/World/Char", garments=("Shirt",))
    points = UsdGeom.Mesh(stage.GetPrimAtPath(c.garments[0])).GetPointsAttr()
    rest = np.asarray(points.Get(), np.float32)
    for frame in (1, 2):  # a simulation cache beside the rest pose
        points.Set(Vt.Vec3fArray.FromNumpy(rest + np.float32(0.3 * frame)), frame)
    stage.GetRootLayer().Save()
    report = transfer_stage(path, tmp_path / "out.usda")
    assert report.garments[0].matched == len(rest)
    assert_verified(tmp_path / "out.usda", c.garments, c.skeleton)


@pytest.mark.parametrize("empty", ["no points", "points blocked"])
def test_an_empty_garment_is_skipped_and_the_rest_bound(tmp_path, capsys, empty):
    """An emptied placeholder or LOD under the SkelRoot: nothing to bind, so it must not stop the build."""
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt",))
    P, counts, indices = usdbuild.garment_geometry(1)
    mesh = usdbuild.add_mesh(c.stage, GARMENT, P[:0] if empty == "no points" else P, [], [])
    if empty == "points blocked":
        mesh.GetPointsAttr().Block()
    c.stage.GetRootLayer().Save()
    out = tmp_path / "out.usda"
    assert main([str(path), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"<{GARMENT}>: has no points: nothing to bind" in err
    assert f"skipped  <{GARMENT}>" in err and f"bound    <{c.garments[0]}>" in err
    stage = assert_verified(out, [c.garments[0]], SKEL)
    assert not stage.GetPrimAtPath(GARMENT).HasAPI(UsdSkel.BindingAPI)
