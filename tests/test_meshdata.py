"""Tests of usd_skin_transfer.usd.meshdata: skeleton, body and garment arrays."""

import dataclasses

import numpy as np
import pytest
import scipy.sparse
from pxr import Usd, UsdGeom, UsdSkel, Vt

import usdbuild as ub
from usd_skin_transfer.errors import BindingError, MeshError
from usd_skin_transfer.usd import bind_pose, meshdata
from usd_skin_transfer.usd.discovery import discover


def _load(ch):
    plan = discover(ch.stage)[0]
    skel = bind_pose.read_skeleton(ch.stage, plan.skeleton)
    return plan, skel


def _dense(points, joints=len(ub.JOINTS)):
    ji, jw = ub.smooth_weights(points)
    w = np.zeros((len(points), joints))
    np.put_along_axis(w, ji, jw, axis=1)
    return w


def _outward(points, triangles, centre):
    corners = points[triangles]
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])  # face normals
    c = points[triangles].mean(axis=1) - centre
    c[:, 1] = 0          # tubes are vertical: compare against the radial direction
    return np.einsum("ij,ij->i", n, c) > 0


# --- skeleton -------------------------------------------------------------


def test_read_skeleton():
    ch = ub.make_character(skeleton_offset=(1, 2, 3))
    _, skel = _load(ch)
    assert skel.path == "/Char/Skel" and skel.joints == ub.JOINTS
    assert skel.parents[0] == -1 and skel.parents[ub.HEAD] == ub.JOINTS.index("Hips/Spine/Chest/Neck")
    assert skel.bind_transforms.shape == skel.rest_local.shape == (17, 4, 4)
    np.testing.assert_allclose(skel.bind_transforms[:, 3, :3], ub.JOINT_POSITIONS, atol=1e-12)
    np.testing.assert_allclose(skel.skel_to_world[3, :3], [1, 2, 3])


def test_rest_derived_from_bind_when_missing():
    with_rest = _load(ub.make_character())[1]
    without = _load(ub.make_character(rest_transforms=False))[1]
    np.testing.assert_allclose(without.rest_local, with_rest.rest_local, atol=1e-12)
    np.testing.assert_allclose(without.rest_local[1][3, :3], [0, 0.15, 0], atol=1e-12)


def test_read_skeleton_errors():
    ch = ub.make_character()
    with pytest.raises(BindingError, match="</Char/Body/Torso>: is not a Skeleton"):
        bind_pose.read_skeleton(ch.stage, "/Char/Body/Torso")
    UsdSkel.Skeleton(ch.stage.GetPrimAtPath(ch.skeleton)).GetBindTransformsAttr().Set(
        Vt.Matrix4dArray(3))
    with pytest.raises(BindingError, match="</Char/Skel>: bindTransforms has 3 matrices for 17"):
        bind_pose.read_skeleton(ch.stage, ch.skeleton)


# --- body -----------------------------------------------------------------


def test_read_body_points_weights_and_metadata():
    ch = ub.make_character()
    plan, skel = _load(ch)
    body = meshdata.read_body(ch.stage, plan, skel)
    pts = ub.body_geometry()[0]
    np.testing.assert_allclose(body.points, pts, atol=1e-6)
    assert scipy.sparse.isspmatrix_csr(body.weights) and body.weights.dtype == np.float64
    assert body.weights.shape == (len(pts), 17)
    np.testing.assert_allclose(body.weights.toarray(), _dense(pts), atol=1e-6)
    assert body.max_influences == 4 and body.skinning_method == "classicLinear"
    assert body.triangles.shape == (2 * 5 * 12, 3)
    assert _outward(body.points, body.triangles, [0, 1.2, 0]).all()


def test_joints_subset_is_remapped_to_skeleton_order():
    ch = ub.make_character(body_joints_subset=True)
    joints = UsdSkel.BindingAPI(ch.stage.GetPrimAtPath(ch.bodies[0])).GetJointsAttr().Get()
    assert 0 < len(joints) < 17
    plan, skel = _load(ch)
    body = meshdata.read_body(ch.stage, plan, skel)
    np.testing.assert_allclose(body.weights.toarray(), _dense(ub.body_geometry()[0]), atol=1e-6)


def test_joints_subset_typo_is_an_error():
    ch = ub.make_character(body_joints_subset=True)
    attr = UsdSkel.BindingAPI(ch.stage.GetPrimAtPath(ch.bodies[0])).GetJointsAttr()
    attr.Set(Vt.TokenArray(["Hips/Spin"] + list(attr.Get())[1:]))
    plan, skel = _load(ch)
    with pytest.raises(BindingError, match=r"</Char/Body/Torso>: skel:joints names 1 joint.*Hips/Spin"):
        meshdata.read_body(ch.stage, plan, skel)


def test_body_geom_bind_gives_skeleton_space_points():
    g = ub.matrix((0.3, -0.2, 0.5), (1, 1, 0), 35, scale=1.5)
    ch = ub.make_character(body_geom_bind=g, split_body=True)
    authored = np.asarray(UsdGeom.Mesh(ch.stage.GetPrimAtPath(ch.bodies[0])).GetPointsAttr().Get())
    assert np.abs(authored - ub.body_geometry()[0]).max() > 0.1
    plan, skel = _load(ch)
    body = meshdata.read_body(ch.stage, plan, skel)
    expected = np.vstack([ub.body_geometry()[0], ub.arms_geometry()[0]])
    np.testing.assert_allclose(body.points, expected, atol=1e-5)


def test_mirroring_geom_bind_flips_winding():
    ch = ub.make_character(body_geom_bind=ub.matrix(scale=(-1, 1, 1)))
    plan, skel = _load(ch)
    body = meshdata.read_body(ch.stage, plan, skel)
    assert _outward(body.points, body.triangles, [0, 1.2, 0]).all()


def test_several_bodies_concatenated():
    ch = ub.make_character(split_body=True)
    plan, skel = _load(ch)
    body = meshdata.read_body(ch.stage, plan, skel)
    n_torso = len(ub.body_geometry()[0])
    n_arms = len(ub.arms_geometry()[0])
    assert body.paths == ch.bodies and body.offsets == (0, n_torso, n_torso + n_arms)
    assert body.points.shape == (n_torso + n_arms, 3)
    arm_tris = body.triangles[len(ub.body_geometry()[1]) * 2:]
    assert arm_tris.min() == n_torso and body.triangles.max() == n_torso + n_arms - 1
    np.testing.assert_allclose(body.weights.sum(axis=1), 1, atol=1e-6)


def test_body_of_another_skeleton_is_an_error():
    ch = ub.make_character()
    ub.define_skeleton(ch.stage, "/Char/Kid/Skel")
    ub.add_body(ch.stage, "/Char/Kid/Body", "/Char/Kid/Skel", *ub.body_geometry())
    plan = discover(ch.stage, bodies=["/Char/Body/Torso"])[0]
    skel = bind_pose.read_skeleton(ch.stage, plan.skeleton)
    other = dataclasses.replace(plan, bodies=("/Char/Kid/Body",))
    with pytest.raises(BindingError, match="</Char/Kid/Body>: is bound to </Char/Kid/Skel>, not to </Char/Skel>"):
        meshdata.read_body(ch.stage, other, skel)
    with pytest.raises(BindingError, match="</Char/Garments/Shirt>: UsdSkel finds no joint influences"):
        meshdata.read_body(ch.stage, dataclasses.replace(plan, bodies=ch.garments), skel)


def test_skinning_method_is_read():
    ch = ub.make_character()
    UsdSkel.BindingAPI(ch.stage.GetPrimAtPath(ch.bodies[0])).CreateSkinningMethodAttr("dualQuaternion")
    plan, skel = _load(ch)
    assert meshdata.read_body(ch.stage, plan, skel).skinning_method == "dualQuaternion"


def _rebind_body(ch, indices, weights, **kw):
    ub.bind_mesh(ch.stage, ch.bodies[0], ch.skeleton, indices, weights, **kw)


@pytest.mark.parametrize("case, error, words", [
    ("index_high", BindingError, r"1 jointIndices outside \[0, 17\) \(first: 17\)"),
    ("index_negative", BindingError, r"jointIndices outside \[0, 17\)"),
    ("subset_index_high", BindingError, r"jointIndices outside \[0, 2\)"),
    ("short_weights", BindingError, r"jointIndices has 144 values, jointWeights has 142 values; expected 144"),
    ("nan_weights", BindingError, "NaN"),
    ("nan_points", MeshError, r"1 of 72 points are NaN"),
    ("bad_counts", MeshError, "add up to"),
    ("bad_face_index", MeshError, r"faceVertexIndices outside \[0, 72\)"),
])
def test_body_errors_name_the_body(case, error, words):
    ch = ub.make_character()
    n = len(ub.body_geometry()[0])
    ji, jw = np.zeros((n, 2), int), np.tile([0.5, 0.5], (n, 1))
    mesh = UsdGeom.Mesh(ch.stage.GetPrimAtPath(ch.bodies[0]))
    if case == "index_high":
        ji[5, 1] = 17
        _rebind_body(ch, ji, jw)
    elif case == "index_negative":
        ji[5, 1] = -1
        _rebind_body(ch, ji, jw)
    elif case == "subset_index_high":
        ji[5, 1] = 2
        _rebind_body(ch, ji, jw, joints=["Hips", "Hips/Spine"])
    elif case == "short_weights":
        _rebind_body(ch, ji, jw[:-1])
    elif case == "nan_weights":
        jw[3, 0] = np.nan
        _rebind_body(ch, ji, jw)
    elif case == "nan_points":
        pts = np.array(mesh.GetPointsAttr().Get())
        pts[7] = np.nan
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts))
    elif case == "bad_counts":
        mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray([4, 4, 3]))
    elif case == "bad_face_index":
        idx = np.array(mesh.GetFaceVertexIndicesAttr().Get())
        idx[0] = 999
        mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(idx))
    plan, skel = _load(ch)
    with pytest.raises(error, match=r"^</Char/Body/Torso>: .*" + words):
        meshdata.read_body(ch.stage, plan, skel)


# --- garment --------------------------------------------------------------


def test_garment_lines_up_whatever_the_transforms():
    garments = {"Shirt": None, "Coat": ub.matrix((0.1, 0.2, 0), (0, 1, 0), 30)}
    ch = ub.make_character(garments=garments, skeleton_offset=ub.matrix((0, 0.5, 1), (1, 0, 0), 10),
                           root_xform=ub.matrix((2, 0, 0), (0, 1, 0), 45))
    plan, skel = _load(ch)
    for i, path in enumerate(ch.garments):
        g = meshdata.read_garment(ch.stage, path, skel)
        np.testing.assert_allclose(g.points, ub.garment_geometry(i)[0], atol=1e-5)
        prim = ch.stage.GetPrimAtPath(path)
        local = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(), dtype=np.float64)
        np.testing.assert_allclose(g.points_local, local)
        w = np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
        np.testing.assert_allclose(g.geom_bind, w @ np.linalg.inv(skel.skel_to_world), atol=1e-12)
        assert _outward(g.points, g.triangles, [0, 1.2, 0]).all()


def test_garment_quads_and_holes_triangulated():
    ch = ub.make_character(garments=())
    pts, counts, idx = ub.garment_geometry()
    ub.add_garment(ch.stage, "/Char/Garments/Skirt", pts, counts, idx, hole_indices=[0, 5],
                   skeleton=ch.skeleton)
    plan, skel = _load(ch)
    g = meshdata.read_garment(ch.stage, "/Char/Garments/Skirt", skel)
    assert g.triangles.shape == (2 * (len(counts) - 2), 3)
    np.testing.assert_array_equal(g.triangles[:2], [idx[[4, 5, 6]], idx[[4, 6, 7]]])


@pytest.mark.parametrize("left, mirror, outward", [
    (False, False, True), (True, False, False), (False, True, True), (True, True, False)])
def test_winding_follows_orientation_and_mirroring(left, mirror, outward):
    # The local tube is wound counter-clockwise seen from outside; a mirroring
    # transform must not turn it inside out, and leftHanded means its front
    # (what our right-handed normals point to) is the inside.
    ch = ub.make_character(garments=())
    pts, counts, idx = ub.garment_geometry()
    mesh = ub.add_garment(ch.stage, "/Char/Garments/Shirt", pts, counts, idx,
                          xform=ub.matrix(scale=(-1, 1, 1)) if mirror else None)
    if left:
        mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
    plan, skel = _load(ch)
    g = meshdata.read_garment(ch.stage, "/Char/Garments/Shirt", skel)
    assert (np.linalg.det(g.geom_bind[:3, :3]) < 0) == mirror
    assert (_outward(g.points, g.triangles, [0, 1.2, 0]) == outward).all()


def test_time_sampled_points_use_earliest_time():
    ch = ub.make_character()
    mesh = UsdGeom.Mesh(ch.stage.GetPrimAtPath(ch.garments[0]))
    pts = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float32)
    mesh.GetPointsAttr().Clear()
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts), 5)
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts + 1), 10)
    plan, skel = _load(ch)
    g = meshdata.read_garment(ch.stage, ch.garments[0], skel)
    np.testing.assert_allclose(g.points, ub.garment_geometry()[0], atol=1e-6)


@pytest.mark.parametrize("case, words", [
    ("nan", r"2 of 80 points are NaN or infinite"),
    ("index", r"faceVertexIndices outside \[0, 80\)"),
    ("counts", r"faceVertexCounts add up to"),
    ("negative", r"negative faceVertexCounts"),
    ("not_mesh", r"not a Mesh"),
])
def test_garment_errors_name_the_garment(case, words):
    ch = ub.make_character()
    path = ch.garments[0]
    mesh = UsdGeom.Mesh(ch.stage.GetPrimAtPath(path))
    if case == "nan":
        pts = np.array(mesh.GetPointsAttr().Get())
        pts[[3, 9], 1] = [np.nan, np.inf]
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts))
    elif case == "index":
        idx = np.array(mesh.GetFaceVertexIndicesAttr().Get())
        idx[-1] = 80
        mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(idx))
    elif case == "counts":
        mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray([4] * 10))
    elif case == "negative":
        counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
        counts[:2] = [-4, 12]
        mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(counts))
    plan, skel = _load(ch)
    if case == "not_mesh":
        path = "/Char/Garments"
    with pytest.raises(MeshError, match=rf"^<{path}>: .*" + words):
        meshdata.read_garment(ch.stage, path, skel)


def test_layer_composition_garments_line_up(tmp_path):
    case = ub.write_layer_composition(tmp_path)
    stage = Usd.Stage.Open(case.root_layer)
    plan = discover(stage)[0]
    skel = bind_pose.read_skeleton(stage, plan.skeleton)
    body = meshdata.read_body(stage, plan, skel)
    assert body.points.shape == (72, 3)
    expected = {"Pants": 1, "Shirt": 0, "Hat": 2, "Jacket": 3}
    for name, path in case.garments.items():
        g = meshdata.read_garment(stage, path, skel)
        np.testing.assert_allclose(g.points, ub.garment_geometry(expected[name])[0], atol=1e-5)
    jacket = meshdata.read_garment(stage, case.garments["Jacket"], skel)
    np.testing.assert_allclose(jacket.geom_bind[3, :3], [0, 0, 0.3], atol=1e-12)


# --- real case ------------------------------------------------------------


@pytest.mark.cases
def test_real_case_body_and_garments(shared_cases):
    stage = Usd.Stage.Open(str(shared_cases / "rpm_dress_heels" / "stage.usda"))
    plan = discover(stage)[0]
    skel = bind_pose.read_skeleton(stage, plan.skeleton)
    assert len(skel.joints) == 56 and skel.parents[0] == -1
    body = meshdata.read_body(stage, plan, skel)
    assert body.weights.shape == (body.points.shape[0], 56) and body.points.shape == (3712, 3)
    assert body.max_influences == 4
    np.testing.assert_allclose(body.weights.sum(axis=1), 1, atol=1e-4)
    from scipy.spatial import cKDTree
    tree = cKDTree(body.points)
    lo, hi = body.points.min(axis=0), body.points.max(axis=0)
    for g in plan.garments:
        arrays = meshdata.read_garment(stage, g.path, skel)
        dist, _ = tree.query(arrays.points)
        # Garments are modeled on the body in bind pose: close, never far away.
        assert np.median(dist) < 0.08, g.path
        assert (arrays.points > lo - 0.1).all() and (arrays.points < hi + 0.1).all()
        np.testing.assert_allclose(arrays.geom_bind, np.eye(4), atol=1e-9)


def test_unweighted_body_points_are_a_warning_naming_the_body(caplog):
    ch = ub.make_character()
    ji, jw = ub.smooth_weights(ub.body_geometry()[0])
    jw[:10] = 0.0
    _rebind_body(ch, ji, jw)
    plan, skel = _load(ch)
    with caplog.at_level("WARNING", logger="usd_skin_transfer.usd"):
        meshdata.read_body(ch.stage, plan, skel)
    assert "</Char/Body/Torso>: 10 of 72 body points have no weight" in caplog.text
    assert "not summing to 1" not in caplog.text


def test_a_body_with_no_weight_at_all_is_an_error_naming_the_body():
    ch = ub.make_character()
    ji, jw = ub.smooth_weights(ub.body_geometry()[0])
    _rebind_body(ch, ji, np.zeros_like(jw))
    plan, skel = _load(ch)
    with pytest.raises(BindingError, match=r"^</Char/Body/Torso>: no body point bound to </Char/Skel> has a positive"):
        meshdata.read_body(ch.stage, plan, skel)
