"""One garment, encoded every way a pipeline sends it: the same weights each time.

The garment keeps its place on the body and its points' order. Only the way the stage
encodes it changes: the layer it lives in (the root layer, a sublayer, a reference, a
payload, a selected variant), its own transform (moved, turned, mirrored, scaled), its
polygons (quads or triangles, wound right- or left-handed), whether its points are a
default value or a time sample, and whether the binding goes in place or into an
overlay. Each encoding must bind, pass verification, and give the weights the plain
encoding gives, in the order of its points.
"""

import itertools

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdSkel, UsdUtils, Vt

import usdbuild
from test_pipeline import assert_verified
from usd_skin_transfer import transfer_stage

GARMENT = "/Char/Garments/Piece"
PLACEMENTS = ("root", "sublayer", "reference", "payload", "variant")
# Transforms exact in binary (quarter turns, mirrors, powers of two) but for the
# translation, whose float32 rounding of the local points is the only noise.
TRANSFORMS = {
    "none": None,
    "moved": usdbuild.matrix(translate=(0.25, -0.5, 0.125)),
    "turned": usdbuild.matrix(rotate_axis=(0, 1, 0), degrees=90.0, translate=(0.5, 0.0, 0.0)),
    "mirrored": usdbuild.matrix(scale=(-1.0, 1.0, 1.0)),
    "scaled": usdbuild.matrix(scale=(2.0, 0.5, 1.0), rotate_axis=(1, 0, 0), degrees=-90.0),
}
#: Largest weight difference allowed: the moved garment's points are float32 in its own frame.
WEIGHT_TOLERANCE = 1e-5


def _local_garment(xform, left_handed, triangles):
    """The garment's (points, counts, indices) in its own frame, wound as asked."""
    points, counts, indices = usdbuild.garment_geometry(0)
    if triangles:
        quads = np.asarray(indices).reshape(-1, 4)
        # The same fan the reader cuts quads into, so the triangles do not change.
        indices = quads[:, [0, 1, 2, 0, 2, 3]].ravel()
        counts = np.full(2 * len(quads), 3)
    matrix = np.eye(4) if xform is None else np.asarray(xform)
    local = usdbuild.transform(points, np.linalg.inv(matrix))
    if (np.linalg.det(matrix[:3, :3]) < 0) != left_handed:
        indices = usdbuild.reverse_polygons(counts, indices)
    return local, counts, indices


def _author_mesh(stage, path, xform, left_handed, triangles, sampled):
    local, counts, indices = _local_garment(xform, left_handed, triangles)
    mesh = usdbuild.add_mesh(stage, path, local, counts, indices, xform=xform)
    if left_handed:
        mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
    if sampled:
        attr = mesh.GetPointsAttr()
        attr.Clear()
        attr.Set(Vt.Vec3fArray.FromNumpy(np.asarray(local, np.float32)), Usd.TimeCode(1.0))
    return mesh


def build(directory, placement, transform="none", left_handed=False, triangles=False, sampled=False):
    """The standard character in ``char.usda`` with the garment encoded as asked; its path."""
    path = directory / "char.usda"
    character = usdbuild.make_character(str(path), garments=())
    stage = character.stage
    mesh_args = (TRANSFORMS[transform], left_handed, triangles, sampled)
    UsdGeom.Xform.Define(stage, "/Char/Garments")
    if placement == "root":
        _author_mesh(stage, GARMENT, *mesh_args)
    elif placement == "sublayer":
        layer = usdbuild.new_stage(str(directory / "piece.usda"))
        layer.OverridePrim("/Char")
        UsdGeom.Xform.Define(layer, "/Char/Garments")
        _author_mesh(layer, GARMENT, *mesh_args)
        layer.GetRootLayer().Save()
        stage.GetRootLayer().subLayerPaths.append("./piece.usda")
    elif placement in ("reference", "payload"):
        asset = usdbuild.new_stage(str(directory / "piece.usda"))
        _author_mesh(asset, "/Piece", *mesh_args)
        asset.SetDefaultPrim(asset.GetPrimAtPath("/Piece"))
        asset.GetRootLayer().Save()
        prim = stage.DefinePrim(GARMENT)
        arcs = prim.GetReferences() if placement == "reference" else prim.GetPayloads()
        (arcs.AddReference if placement == "reference" else arcs.AddPayload)("./piece.usda")
    else:
        group = stage.GetPrimAtPath("/Char/Garments")
        outfit = group.GetVariantSets().AddVariantSet("outfit")
        for name in ("bare", "dressed"):
            outfit.AddVariant(name)
        outfit.SetVariantSelection("dressed")
        with outfit.GetVariantEditContext():
            _author_mesh(stage, GARMENT, *mesh_args)
    stage.GetRootLayer().Save()
    return path


def bound_weights(path, overlay=None):
    """Bind the garment (in place, or into ``overlay``), verify it, and return its (n, J) weights."""
    report = transfer_stage(path, overlay)
    assert report.ok and [g.status for g in report.garments] == ["bound"], report.to_dict()
    return composed_weights(assert_verified(overlay or path, [GARMENT], "/Char/Skel"))


def composed_weights(stage):
    """The garment's (n, J) weights as ``stage`` composes them."""
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath(GARMENT))
    indices, weights = binding.GetJointIndicesPrimvar(), binding.GetJointWeightsPrimvar()
    k = indices.GetElementSize()
    dense = np.zeros((len(indices.Get()) // k, len(usdbuild.JOINTS)))
    np.add.at(dense, (np.repeat(np.arange(len(dense)), k), np.asarray(indices.Get())), np.asarray(weights.Get()))
    return dense


def _has_binding(layer_path, spec_path):
    """Whether the layer file holds joint weights on that spec (read from disk, not a layer in memory)."""
    on_disk = Sdf.Layer.OpenAsAnonymous(str(layer_path))
    return bool(on_disk.GetPropertyAtPath(f"{spec_path}.primvars:skel:jointWeights"))


def _refit_in_root_layer(path):
    """Override the garment's points in the stage's root layer, 5 % wider (a shot's refit)."""
    stage = Usd.Stage.Open(str(path))
    points = stage.GetPrimAtPath(GARMENT).GetAttribute("points")
    points.Set(Vt.Vec3fArray.FromNumpy((np.asarray(points.Get()) * (1.05, 1.0, 1.05)).astype(np.float32)))
    stage.GetRootLayer().Save()


@pytest.fixture(scope="module")
def plain_weights(tmp_path_factory):
    return bound_weights(build(tmp_path_factory.mktemp("plain"), "root"))


# Every placement with every transform, in place and into an overlay; the winding, the
# triangles and the time samples vary along with them so that each placement meets each value.
ENCODINGS = [(placement, transform, (a + b) % 2 == 1, (a + b // 2) % 2 == 1, b % 3 == a % 3, overlay)
             for (a, placement), (b, transform), overlay
             in itertools.product(enumerate(PLACEMENTS), enumerate(TRANSFORMS), (False, True))]


@pytest.mark.parametrize("placement,transform,left_handed,triangles,sampled,overlay", ENCODINGS,
                         ids=["-".join(str(v) for v in e) for e in ENCODINGS])
def test_every_encoding_gives_the_plain_encodings_weights(tmp_path, plain_weights, placement, transform,
                                                          left_handed, triangles, sampled, overlay):
    path = build(tmp_path, placement, transform, left_handed, triangles, sampled)
    weights = bound_weights(path, tmp_path / "out.usda" if overlay else None)
    assert np.abs(weights - plain_weights).max() < WEIGHT_TOLERANCE


def test_the_encodings_cover_every_value_under_every_placement():
    for placement in PLACEMENTS:
        mine = [e for e in ENCODINGS if e[0] == placement]
        assert {e[1] for e in mine} == set(TRANSFORMS)
        for column in range(2, 6):
            assert {e[column] for e in mine} == {False, True}, (placement, column)


def test_the_layers_the_garment_lives_in_are_its_own(tmp_path):
    """In place, the binding lands in the layer that defines the garment, not the root layer."""
    for placement in ("sublayer", "reference", "payload"):
        directory = tmp_path / placement
        directory.mkdir()
        path = build(directory, placement)
        bound_weights(path)
        spec_path = GARMENT if placement == "sublayer" else "/Piece"
        assert _has_binding(directory / "piece.usda", spec_path), placement
        assert not _has_binding(path, GARMENT), placement


def test_a_body_whose_points_are_only_a_time_sample_gives_the_same_weights(tmp_path, plain_weights):
    """An animated cache exports the body's points at a time; the rest pose is its earliest."""
    path = build(tmp_path, "root")
    stage = Usd.Stage.Open(str(path))
    points = UsdGeom.Mesh(stage.GetPrimAtPath("/Char/Body/Torso")).GetPointsAttr()
    rest = points.Get()
    points.Clear()
    points.Set(rest, Usd.TimeCode(101.0))
    points.Set(Vt.Vec3fArray.FromNumpy(np.asarray(rest, np.float32) * 1.5), Usd.TimeCode(102.0))
    stage.GetRootLayer().Save()
    assert np.abs(bound_weights(path) - plain_weights).max() < WEIGHT_TOLERANCE


def _xform_ops_garment(stage):
    """The garment placed by translate, rotateY and scale ops (not one matrix), points compensated."""
    points, counts, indices = usdbuild.garment_geometry(0)
    mesh = usdbuild.add_mesh(stage, GARMENT, points, counts, indices)
    xformable = UsdGeom.Xformable(mesh)
    xformable.AddTranslateOp().Set((0.25, 0.5, -0.25))
    xformable.AddRotateYOp().Set(90.0)
    xformable.AddScaleOp().Set((2.0, 1.0, 0.5))
    world = np.asarray(xformable.ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(
        usdbuild.transform(points, np.linalg.inv(world)).astype(np.float32)))


def _character(directory, name, **options):
    """The standard character with options of ``make_character``, the garment lined up with its body."""
    path = directory / "char.usda"
    group_xform = options.pop("group_xform", None)
    c = usdbuild.make_character(str(path), garments=(), **options)
    group = UsdGeom.Xform.Define(c.stage, "/Char/Garments")
    if group_xform is not None:
        usdbuild.set_xform(group.GetPrim(), group_xform)
    if name == "xform ops":
        _xform_ops_garment(c.stage)
    else:
        usdbuild.add_garment(c.stage, GARMENT, *usdbuild.garment_geometry(0), skeleton=c.skeleton)
    if name == "Z-up":
        usdbuild.make_z_up(c.stage)
    c.stage.GetRootLayer().Save()
    if name == "binary":
        binary = directory / "char.usdc"
        Sdf.Layer.FindOrOpen(str(path)).Export(str(binary))
        return binary
    if name == "usdz package":
        package = directory / "char.usdz"
        assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(path)), str(package))
        return package
    return path


CHARACTERS = {
    "SkelRoot moved and turned": dict(root_xform=usdbuild.matrix(translate=(1.0, 0.0, -2.0), degrees=90.0)),
    "skeleton moved": dict(skeleton_offset=(0.5, 0.0, 0.25)),
    "body geomBindTransform": dict(body_geom_bind=usdbuild.matrix(translate=(0.0, -1.0, 0.0), degrees=90.0)),
    "body skel:joints a reordered subset": dict(body_joints_subset=True),
    "garment group moved": dict(group_xform=usdbuild.matrix(translate=(0.0, 0.25, 0.5), degrees=-90.0)),
    "xform ops": {},
    "Z-up": {},
    "binary": {},
    "usdz package": {},
}


@pytest.mark.parametrize("name", CHARACTERS)
def test_every_character_encoding_gives_the_plain_encodings_weights(tmp_path, plain_weights, name):
    path = _character(tmp_path, name, **CHARACTERS[name])
    # A package cannot be written into, so it gets an overlay (in place it is refused: test_failures).
    overlay = tmp_path / "out.usda" if name in ("binary", "usdz package") else None
    assert np.abs(bound_weights(path, overlay) - plain_weights).max() < WEIGHT_TOLERANCE


def test_a_stronger_layer_overriding_a_shared_assets_points_keeps_the_binding(tmp_path):
    """A shot refitting a garment asset other shots share: the weights for its points go
    in the shot, the asset keeps the weights for its own, and reruns change nothing."""
    refitted = build(tmp_path, "reference")
    plain = tmp_path / "plain_shot.usda"
    Sdf.Layer.FindOrOpen(str(refitted)).Export(str(plain))
    _refit_in_root_layer(refitted)
    refitted_weights = bound_weights(refitted)
    assert _has_binding(refitted, GARMENT) and not _has_binding(tmp_path / "piece.usda", "/Piece")
    plain_weights = bound_weights(plain)
    assert _has_binding(tmp_path / "piece.usda", "/Piece")
    assert np.abs(refitted_weights - plain_weights).max() > 1e-3     # the refit moved the weights
    for shot, weights in ((refitted, refitted_weights), (plain, plain_weights)):
        report = transfer_stage(shot)
        assert [g.freshness for g in report.garments] == ["up-to-date"], shot.name
        np.testing.assert_array_equal(composed_weights(Usd.Stage.Open(str(shot))), weights)


def test_a_stronger_sublayer_overriding_the_points_keeps_the_binding(tmp_path):
    """The same within one layer stack: the garment's layer is a sublayer, the root layer refits it."""
    path = build(tmp_path, "sublayer")
    _refit_in_root_layer(path)
    bound_weights(path)
    assert _has_binding(path, GARMENT) and not _has_binding(tmp_path / "piece.usda", GARMENT)
    assert [g.freshness for g in transfer_stage(path).garments] == ["up-to-date"]


def test_points_from_a_value_clip_give_the_same_weights(tmp_path, plain_weights):
    """An exported cache can arrive as value clips: the points resolve from a clip layer,
    and the binding goes in the layer holding the clip metadata, as for any opinion there."""
    path = build(tmp_path, "root")
    clip = usdbuild.new_stage(str(tmp_path / "clip.usda"))
    mesh = clip.OverridePrim(GARMENT)
    stage = Usd.Stage.Open(str(path))
    points = stage.GetPrimAtPath(GARMENT).GetAttribute("points")
    for time in (0.0, 2.0):
        mesh.CreateAttribute("points", Sdf.ValueTypeNames.Point3fArray).Set(points.Get(), time)
    clip.GetRootLayer().Save()
    points.Clear()
    clips = Usd.ClipsAPI(stage.GetPrimAtPath(GARMENT))
    clips.SetClipAssetPaths([Sdf.AssetPath("./clip.usda")])
    clips.SetClipPrimPath(GARMENT)
    clips.SetClipActive([(0.0, 0)])
    clips.SetClipTimes([(0.0, 0.0), (2.0, 2.0)])
    stage.GetRootLayer().Save()
    assert points.GetResolveInfo().GetSource() == Usd.ResolveInfoSourceValueClips
    assert np.abs(bound_weights(path) - plain_weights).max() < WEIGHT_TOLERANCE
    assert _has_binding(path, GARMENT) and not _has_binding(tmp_path / "clip.usda", GARMENT)


def test_a_sublayer_offset_in_time_gives_the_same_weights(tmp_path, plain_weights):
    """A sublayer placed at an offset and a scale in time: its points' one sample lands at
    another stage time, and that is the time they are read at."""
    path = build(tmp_path, "sublayer", sampled=True)
    root = Sdf.Layer.FindOrOpen(str(path))
    root.subLayerOffsets[0] = Sdf.LayerOffset(10.0, 2.0)
    root.Save()
    stage = Usd.Stage.Open(str(path))
    assert stage.GetPrimAtPath(GARMENT).GetAttribute("points").GetTimeSamples() == [12.0]
    assert np.abs(bound_weights(path) - plain_weights).max() < WEIGHT_TOLERANCE
    assert _has_binding(tmp_path / "piece.usda", GARMENT)
