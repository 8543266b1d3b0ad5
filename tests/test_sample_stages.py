"""The committed sample character: in sync with its generator and valid UsdSkel input.

The generator is run into a temporary folder and compared with the committed
files, so the stages can never drift from ``sample_stages/make_sample_stages.py``.
The other tests open the committed root layer and check what a skin-transfer
tool relies on: a discoverable weighted body, unbound garments in the stated
layers, and two distractors.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdSkel, UsdValidation, Vt

SAMPLE_DIR = Path(__file__).resolve().parents[1] / "sample_stages"
CHARACTER_DIR = SAMPLE_DIR / "character"
ROOT_LAYER = CHARACTER_DIR / "character.usda"

#: Composed garment path -> (file of its defining layer, how it is composed in).
GARMENT_LAYERS = {
    "/Character/Garments/LooseTop": ("character.usda", "root layer"),
    "/Character/Garments/Skirt": ("garments_sublayer.usda", "sublayer"),
    "/Character/Garments/TightTop": ("tight_top.usda", "reference"),
    "/Character/Garments/Trousers": ("trousers.usdc", "payload"),
    "/Character/Garments/CollarRig/Collar": ("collar.usda", "transformed reference"),
}


def _load_generator():
    """Import the generator script as a module (it is not part of the package)."""
    spec = importlib.util.spec_from_file_location(
        "make_sample_stages", SAMPLE_DIR / "make_sample_stages.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def generator():
    """The generator script, imported once per module."""
    return _load_generator()


@pytest.fixture(scope="module")
def stage():
    """The committed root layer, payloads loaded."""
    return Usd.Stage.Open(str(ROOT_LAYER), Usd.Stage.LoadAll)


@pytest.fixture(scope="module")
def skel_cache(stage):
    """(SkelRoot, populated UsdSkel.Cache) of the committed character."""
    root = UsdSkel.Root(stage.GetPrimAtPath("/Character"))
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    return root, cache


def _layer_text(path):
    """Text form of a layer, so ``.usdc`` files compare by content, not bytes."""
    return Sdf.Layer.OpenAsAnonymous(str(path)).ExportToString()


def test_committed_files_match_generator(generator, tmp_path):
    generator.write_character(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(generator.FILES)
    for name in generator.FILES:
        fresh, committed = tmp_path / name, CHARACTER_DIR / name
        assert committed.is_file(), f"{name} not committed"
        if name.endswith(".usda"):
            assert fresh.read_bytes() == committed.read_bytes(), (
                f"{name} drifted: run python sample_stages/make_sample_stages.py")
        else:
            assert _layer_text(fresh) == _layer_text(committed), f"{name} drifted"


def test_stage_metadata_and_relative_paths(stage):
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/Character")
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetPrimAtPath("/Character").GetTypeName() == "SkelRoot"
    for layer in stage.GetLayerStack() + [Sdf.Layer.Find(str(ROOT_LAYER))]:
        for asset in layer.GetCompositionAssetDependencies():
            assert asset.startswith("./"), f"{layer.identifier}: {asset} is not relative"
    used = {Path(layer.realPath).name for layer in stage.GetUsedLayers() if layer.realPath}
    assert used >= {name for name, _ in GARMENT_LAYERS.values()}


def test_validators_report_no_errors(stage):
    context = UsdValidation.ValidationContext(
        keywords=["UsdSkelValidators", "UsdGeomValidators", "UsdCoreValidators"])
    errors = [e for e in context.Validate(stage)
              if e.GetType() == UsdValidation.ValidationErrorType.Error]
    assert not errors, [e.GetMessage() for e in errors]


def test_skeleton_names_pose_and_height(stage):
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Character/Skeleton"))
    joints = list(skel.GetJointsAttr().Get())
    leaves = [j.split("/")[-1] for j in joints]
    for name in ("Hips", "Spine2", "Head", "LeftForeArm", "RightHand", "LeftToeBase"):
        assert name in leaves
    assert joints[leaves.index("LeftHand")] == "Hips/Spine/Spine1/Spine2/LeftShoulder/" \
        "LeftArm/LeftForeArm/LeftHand"
    topology = UsdSkel.Topology(Vt.TokenArray(joints))
    assert topology.Validate()[0]
    bind, rest = skel.GetBindTransformsAttr().Get(), skel.GetRestTransformsAttr().Get()
    derived = UsdSkel.ComputeJointLocalTransforms(topology, bind)
    assert np.allclose(np.asarray(derived), np.asarray(rest), atol=1e-9)
    body = UsdGeom.Mesh(stage.GetPrimAtPath("/Character/Body"))
    height = np.asarray(body.GetPointsAttr().Get())[:, 1].max()
    assert 1.70 < height < 1.80


def _body_query(skel_cache):
    """Skinning queries found by UsdSkel, keyed by prim path."""
    root, cache = skel_cache
    bindings = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    return {str(q.GetPrim().GetPath()): q for b in bindings for q in b.GetSkinningTargets()}


def test_body_found_with_valid_weights(stage, skel_cache):
    queries = _body_query(skel_cache)
    assert set(queries) == {"/Character/Body", "/Character/Hat"}
    query = queries["/Character/Body"]
    assert query.HasJointInfluences() and not query.IsRigidlyDeformed()
    assert query.GetNumInfluencesPerComponent() == 4
    n_points = len(UsdGeom.Mesh(query.GetPrim()).GetPointsAttr().Get())
    assert 3000 <= n_points <= 10000
    indices, weights = (np.asarray(a).reshape(n_points, 4) for a in query.ComputeJointInfluences())
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/Character/Skeleton"))
    n_joints = len(skeleton.GetJointsAttr().Get())
    assert indices.min() >= 0 and indices.max() < n_joints
    assert weights.min() >= 0.0
    assert np.allclose(weights.sum(axis=1), 1.0, atol=1e-5)
    assert np.all(np.diff(weights, axis=1) <= 0.0), "influences not sorted by weight"
    assert len(np.unique(indices[:, 0])) == n_joints, "some joint drives nothing"


def test_body_skinned_at_rest_equals_points(stage, skel_cache):
    _, cache = skel_cache
    skel_query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Character/Skeleton")))
    xforms = skel_query.ComputeSkinningTransforms(Usd.TimeCode.Default())
    query = _body_query(skel_cache)["/Character/Body"]
    points = UsdGeom.Mesh(query.GetPrim()).GetPointsAttr().Get()
    skinned = Vt.Vec3fArray(points)
    assert query.ComputeSkinnedPoints(xforms, skinned)
    assert np.abs(np.asarray(skinned) - np.asarray(points)).max() < 1e-5


def _defining_layer(prim):
    """File name of the weakest spec that defines the prim with a type."""
    specs = [s for s in prim.GetPrimStack() if s.specifier == Sdf.SpecifierDef and s.typeName]
    return Path(specs[-1].layer.realPath).name


@pytest.mark.parametrize("path", sorted(GARMENT_LAYERS))
def test_garments_unbound_in_stated_layers(stage, skel_cache, path):
    prim = stage.GetPrimAtPath(path)
    assert prim.IsA(UsdGeom.Mesh), path
    assert _defining_layer(prim) == GARMENT_LAYERS[path][0]
    assert not prim.HasAPI(UsdSkel.BindingAPI)
    assert not [p for p in prim.GetPropertyNames() if p.startswith(("skel:", "primvars:skel:"))]
    assert path not in _body_query(skel_cache)
    assert UsdGeom.Imageable(prim.GetParent()), "typeless parent hides garments from UsdSkel"
    assert 1000 <= len(UsdGeom.Mesh(prim).GetPointsAttr().Get()) <= 10000


def test_transformed_reference_still_sits_on_the_neck(stage):
    rig = UsdGeom.Xformable(stage.GetPrimAtPath("/Character/Garments/CollarRig"))
    assert not np.allclose(np.asarray(rig.GetLocalTransformation()), np.identity(4))
    collar = stage.GetPrimAtPath("/Character/Garments/CollarRig/Collar")
    world = np.asarray(UsdGeom.Xformable(collar).ComputeLocalToWorldTransform(0))
    points = np.asarray(UsdGeom.Mesh(collar).GetPointsAttr().Get(), dtype=np.float64)
    centre = (points @ world[:3, :3] + world[3, :3]).mean(axis=0)
    assert np.allclose(centre[[0, 2]], 0.0, atol=1e-3) and 1.45 < centre[1] < 1.6


def test_distractors_present(stage, skel_cache):
    floor = stage.GetPrimAtPath("/Floor")
    assert floor.IsA(UsdGeom.Mesh) and not floor.HasAPI(UsdSkel.BindingAPI)
    assert not str(floor.GetPath()).startswith("/Character/")
    hat = _body_query(skel_cache)["/Character/Hat"]
    assert hat.HasJointInfluences() and hat.IsRigidlyDeformed()
    assert hat.GetNumInfluencesPerComponent() == 1
    indices, weights = hat.ComputeJointInfluences()
    joints = UsdSkel.Skeleton(stage.GetPrimAtPath("/Character/Skeleton")).GetJointsAttr().Get()
    assert joints[indices[0]].endswith("/Head") and list(weights) == [1.0]
