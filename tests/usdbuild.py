"""Build tiny UsdSkel stages for tests.

Everything here is test scaffolding shared by every test module, so the API is
kept stable: add keyword arguments, never change existing ones.

The standard character (:func:`make_character`) is a 17-joint skeleton (hips,
spine, chest, neck, head, two arm chains, two leg chains) with a torso tube made
of quads as the skinned body and tube-shaped garments around the torso. Geometry
is authored so that, at rest, every garment lines up in world space with the
body whatever transforms are put on the SkelRoot, the Skeleton or the garments.

Matrices follow Gf's row-vector convention everywhere: ``p' = p @ M[:3, :3] + M[3, :3]``.
"""

import dataclasses
import os

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

#: Joint paths of the standard skeleton, parents before children.
JOINTS = (
    "Hips",
    "Hips/Spine",
    "Hips/Spine/Chest",
    "Hips/Spine/Chest/Neck",
    "Hips/Spine/Chest/Neck/Head",
    "Hips/Spine/Chest/LeftArm",
    "Hips/Spine/Chest/LeftArm/LeftForeArm",
    "Hips/Spine/Chest/LeftArm/LeftForeArm/LeftHand",
    "Hips/Spine/Chest/RightArm",
    "Hips/Spine/Chest/RightArm/RightForeArm",
    "Hips/Spine/Chest/RightArm/RightForeArm/RightHand",
    "Hips/LeftUpLeg",
    "Hips/LeftUpLeg/LeftLeg",
    "Hips/LeftUpLeg/LeftLeg/LeftFoot",
    "Hips/RightUpLeg",
    "Hips/RightUpLeg/RightLeg",
    "Hips/RightUpLeg/RightLeg/RightFoot",
)

#: Skeleton-space bind positions of :data:`JOINTS`, shape (17, 3).
JOINT_POSITIONS = np.array([
    (0.0, 1.00, 0.0), (0.0, 1.15, 0.0), (0.0, 1.30, 0.0), (0.0, 1.50, 0.0), (0.0, 1.60, 0.0),
    (0.20, 1.45, 0.0), (0.45, 1.45, 0.0), (0.70, 1.45, 0.0),
    (-0.20, 1.45, 0.0), (-0.45, 1.45, 0.0), (-0.70, 1.45, 0.0),
    (0.10, 0.95, 0.0), (0.10, 0.50, 0.0), (0.10, 0.08, 0.0),
    (-0.10, 0.95, 0.0), (-0.10, 0.50, 0.0), (-0.10, 0.08, 0.0),
])

HEAD = JOINTS.index("Hips/Spine/Chest/Neck/Head")


@dataclasses.dataclass
class Character:
    """Paths of what :func:`make_character` built (all ``str`` prim paths)."""

    stage: Usd.Stage
    root: str
    skeleton: str
    bodies: tuple
    garments: tuple
    rigid: tuple


@dataclasses.dataclass
class LayerCase:
    """What :func:`write_layer_composition` wrote.

    ``root_layer`` is the file to open; ``files`` maps a short name to each file
    written; ``garments`` maps a garment name to its composed prim path.
    """

    root_layer: str
    files: dict
    root: str
    skeleton: str
    body: str
    garments: dict


# ---------------------------------------------------------------------------
# plain geometry (numpy)


def tube(start, end, radius, n_around=12, n_rings=6):
    """Open cylinder of quads from ``start`` to ``end``.

    Parameters
    ----------
    start, end : array_like, shape (3,)
        Centres of the first and last ring.
    radius : float
    n_around : int
        Points per ring.
    n_rings : int
        Number of rings (>= 2).

    Returns
    -------
    points : (n_rings * n_around, 3) float64
    face_counts : (f,) int64, all 4
    face_indices : (4 f,) int64, counter-clockwise seen from outside
    """
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    axis /= np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    ang = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    ring = radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
    t = np.linspace(0.0, 1.0, n_rings)
    centres = start + t[:, None] * (end - start)
    points = (centres[:, None, :] + ring[None, :, :]).reshape(-1, 3)
    r, a = np.meshgrid(np.arange(n_rings - 1), np.arange(n_around), indexing="ij")
    r, a = r.ravel(), a.ravel()
    a1 = (a + 1) % n_around
    quads = np.stack([r * n_around + a, r * n_around + a1,
                      (r + 1) * n_around + a1, (r + 1) * n_around + a], axis=1)
    return points, np.full(len(quads), 4, np.int64), quads.ravel().astype(np.int64)


def box(center, size):
    """Axis-aligned box of 6 outward-facing quads.

    Returns
    -------
    points : (8, 3) float64
    face_counts : (6,) int64
    face_indices : (24,) int64
    """
    c, h = np.asarray(center, float), np.asarray(size, float) / 2
    corners = np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1],
                      [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
    return c + corners * h, np.full(6, 4, np.int64), faces.ravel()


def reverse_polygons(face_counts, face_indices):
    """Reverse the winding of every polygon, keeping its first vertex.

    Parameters
    ----------
    face_counts : (f,) int
    face_indices : (sum(face_counts),) int

    Returns
    -------
    face_indices : (sum(face_counts),) int64, ``(v0, v1, ..., vk)`` → ``(v0, vk, ..., v1)``
    """
    counts = np.asarray(face_counts, np.int64)
    idx = np.asarray(face_indices, np.int64)
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    pos = np.arange(idx.size) - starts
    return idx[starts + np.where(pos == 0, 0, np.repeat(counts, counts) - pos)]


def smooth_weights(points, joint_positions=JOINT_POSITIONS, k=4, sigma=0.12):
    """Gaussian-falloff skin weights, top ``k`` joints per point, rows sum to 1.

    Parameters
    ----------
    points : (n, 3) skeleton-space points
    joint_positions : (J, 3)
    k : int
    sigma : float
        Falloff length.

    Returns
    -------
    indices : (n, k) int64, sorted by descending weight
    weights : (n, k) float64
    """
    d = np.linalg.norm(points[:, None, :] - joint_positions[None, :, :], axis=2)
    w = np.exp(-(d / sigma) ** 2) + 1e-12
    order = np.argsort(-w, axis=1)[:, :k]
    top = np.take_along_axis(w, order, axis=1)
    return order.astype(np.int64), top / top.sum(axis=1, keepdims=True)


def transform(points, matrix):
    """Apply a row-vector 4x4 matrix to (n, 3) points; returns (n, 3) float64."""
    m = np.asarray(matrix, float)
    return np.asarray(points, float) @ m[:3, :3] + m[3, :3]


def matrix(translate=(0, 0, 0), rotate_axis=(0, 1, 0), degrees=0.0, scale=1.0):
    """A Gf.Matrix4d = scale, then rotate, then translate (row-vector order)."""
    s = Gf.Matrix4d(1).SetScale(Gf.Vec3d(*np.broadcast_to(scale, 3).astype(float)))
    r = Gf.Matrix4d(1).SetRotate(Gf.Rotation(Gf.Vec3d(*rotate_axis), degrees))
    t = Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*map(float, translate)))
    return s * r * t


def _gf(m):
    if m is None:
        return None
    if isinstance(m, Gf.Matrix4d):
        return m
    m = np.asarray(m, float)
    if m.shape == (3,):
        return Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*m))
    return Gf.Matrix4d(m.tolist())


# ---------------------------------------------------------------------------
# stages and prims


def new_stage(path=None):
    """A stage with ``upAxis=Y`` and ``metersPerUnit=1``: in memory, or a new file at ``path``."""
    stage = Usd.Stage.CreateNew(str(path)) if path else Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    return stage


def _ensure_parents(stage, path):
    # Mesh.Define would create missing ancestors as typeless defs, which UsdSkel
    # prunes; tests that want a typeless group define it themselves first.
    for anc in Sdf.Path(path).GetParentPath().GetPrefixes():
        if not stage.GetPrimAtPath(anc):
            UsdGeom.Xform.Define(stage, anc)


def set_xform(prim, xform):
    """Author ``xform`` (Gf.Matrix4d, (4,4) or (3,) translation) as one xformOp:transform."""
    UsdGeom.Xformable(prim).MakeMatrixXform().Set(_gf(xform))


def add_mesh(stage, path, points, face_counts, face_indices, xform=None, hole_indices=None):
    """Define a Mesh with the given arrays (authored as default values).

    Missing ancestors are defined as ``Xform`` so UsdSkel finds the mesh.

    Parameters
    ----------
    points : (n, 3) array_like, mesh-local
    face_counts : (f,) int
    face_indices : (sum(face_counts),) int
    xform : Gf.Matrix4d, (4, 4) or (3,), optional
        The mesh's own local transform.
    hole_indices : (h,) int, optional

    Returns
    -------
    mesh : UsdGeom.Mesh
    """
    _ensure_parents(stage, path)
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(points, np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(face_counts, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(face_indices, np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if hole_indices is not None:
        mesh.CreateHoleIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(hole_indices, np.int32)))
    if xform is not None:
        set_xform(mesh.GetPrim(), xform)
    return mesh


def add_garment(stage, path, points, face_counts, face_indices, xform=None, *,
                skeleton=None, hole_indices=None):
    """Define an unbound garment Mesh.

    Parameters
    ----------
    points : (n, 3) array_like
        Without ``skeleton``: mesh-local points as authored. With ``skeleton``
        (a Skeleton prim path): skeleton-space rest points; the local points are
        derived so the garment lines up with the body in world space (and the
        polygons reversed under a mirroring transform, so the local mesh keeps
        its winding).
    face_counts, face_indices : array_like of int
    xform : Gf.Matrix4d, (4, 4) or (3,), optional
        The garment's own local transform.
    skeleton : str, optional
    hole_indices : array_like of int, optional

    Returns
    -------
    mesh : UsdGeom.Mesh
    """
    mesh = add_mesh(stage, path, points, face_counts, face_indices, xform, hole_indices)
    if skeleton is not None:
        t = Usd.TimeCode.Default()
        skel = stage.GetPrimAtPath(skeleton)
        to_local = (UsdGeom.Xformable(skel).ComputeLocalToWorldTransform(t)
                    * mesh.ComputeLocalToWorldTransform(t).GetInverse())
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(
            transform(points, to_local).astype(np.float32)))
        if np.linalg.det(np.asarray(to_local)[:3, :3]) < 0:
            # keep the local mesh outward-wound under a mirroring transform
            mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(
                reverse_polygons(face_counts, face_indices).astype(np.int32)))
    return mesh


def add_instanced_garment(stage, instance="/Char/Garments/Inst", prototype="/Proto", name="Belt"):
    """A garment inside an instanceable prim (an instance proxy); returns the instance prim."""
    proto = stage.CreateClassPrim(prototype)
    add_garment(stage, f"{prototype}/{name}", *garment_geometry())
    _ensure_parents(stage, instance)
    prim = UsdGeom.Xform.Define(stage, instance).GetPrim()
    prim.GetReferences().AddInternalReference(proto.GetPath())
    prim.SetInstanceable(True)
    return prim


def define_skeleton(stage, path, joints=JOINTS, positions=JOINT_POSITIONS, xform=None, rest=True):
    """Define a Skeleton with translation-only bind transforms.

    Parameters
    ----------
    joints : sequence of str
    positions : (J, 3) skeleton-space joint positions
    xform : optional local transform of the Skeleton prim
    rest : bool
        Author ``restTransforms`` (derived from the bind pose); False leaves them out.

    Returns
    -------
    skeleton : UsdSkel.Skeleton
    """
    _ensure_parents(stage, path)
    skel = UsdSkel.Skeleton.Define(stage, path)
    skel.CreateJointsAttr(Vt.TokenArray(list(joints)))
    bind = Vt.Matrix4dArray([Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*map(float, p))) for p in positions])
    skel.CreateBindTransformsAttr(bind)
    if rest:
        skel.CreateRestTransformsAttr(
            UsdSkel.ComputeJointLocalTransforms(UsdSkel.Topology(list(joints)), bind))
    if xform is not None:
        set_xform(skel.GetPrim(), xform)
    return skel


def bind_mesh(stage, mesh_path, skeleton_path, indices, weights, *, joints=None,
              geom_bind=None, constant=False, skinning_method=None):
    """Apply SkelBindingAPI and author a binding on an existing mesh.

    Parameters
    ----------
    skeleton_path : str or None
        Target of ``skel:skeleton``; None authors no relationship (inherit it).
    indices, weights : (n, k) array_like (or (k,) / (1, k) with ``constant``)
        Joint indices (into ``joints`` when given) and weights; written as is,
        so tests can author broken data.
    joints : sequence of str, optional
        ``skel:joints`` to author.
    geom_bind : Gf.Matrix4d or (4, 4), optional
    constant : bool
        Rigid binding (constant interpolation).
    skinning_method : str, optional

    Returns
    -------
    binding : UsdSkel.BindingAPI
    """
    indices, weights = np.atleast_2d(indices), np.atleast_2d(weights)
    prim = stage.GetPrimAtPath(mesh_path)
    api = UsdSkel.BindingAPI.Apply(prim)
    if skeleton_path is not None:
        api.CreateSkeletonRel().SetTargets([Sdf.Path(skeleton_path)])
    api.CreateJointIndicesPrimvar(constant, indices.shape[1]).Set(
        Vt.IntArray.FromNumpy(indices.ravel().astype(np.int32)))
    api.CreateJointWeightsPrimvar(constant, weights.shape[1]).Set(
        Vt.FloatArray.FromNumpy(weights.ravel().astype(np.float32)))
    if joints is not None:
        api.CreateJointsAttr(Vt.TokenArray(list(joints)))
    if geom_bind is not None:
        api.CreateGeomBindTransformAttr(_gf(geom_bind))
    if skinning_method is not None:
        api.CreateSkinningMethodAttr(skinning_method)
    return api


def mark_transferred(stage, path):
    """Mark a garment the way our tool does after binding it (customData ``usdSkinTransfer``)."""
    stage.GetPrimAtPath(path).SetCustomDataByKey("usdSkinTransfer", {"version": "test"})


def body_geometry():
    """Skeleton-space torso tube of quads: (points (72,3), counts (55,), indices (220,))."""
    return tube((0, 0.9, 0), (0, 1.5, 0), 0.15, n_around=12, n_rings=6)


def arms_geometry():
    """Skeleton-space tubes along both arms as one mesh: (points, counts, indices)."""
    lp, lc, li = tube((0.15, 1.45, 0), (0.72, 1.45, 0), 0.05, n_around=8, n_rings=5)
    rp, rc, ri = tube((-0.15, 1.45, 0), (-0.72, 1.45, 0), 0.05, n_around=8, n_rings=5)
    return np.vstack([lp, rp]), np.concatenate([lc, rc]), np.concatenate([li, ri + len(lp)])


def garment_geometry(index=0):
    """Skeleton-space tube around the torso, just outside the body: (points, counts, indices)."""
    return tube((0, 1.0, 0), (0, 1.45, 0), 0.17 + 0.01 * index, n_around=16, n_rings=5)


def add_body(stage, path, skeleton, points, counts, indices, *, subset=False, geom_bind=None):
    """Define a skinned body Mesh with :func:`smooth_weights` over the standard joints.

    Parameters
    ----------
    skeleton : str
        Skeleton path (``skel:skeleton`` target).
    points : (n, 3) skeleton-space rest points
    counts, indices : polygon arrays
    subset : bool
        Author ``skel:joints`` as the used joints in reversed order.
    geom_bind : optional geomBindTransform (points pre-multiplied by its inverse)

    Returns
    -------
    mesh : UsdGeom.Mesh
    """
    ji, jw = smooth_weights(points)
    joints = None
    if subset:
        # Author only the used joints, in reversed skeleton order, so that
        # prim-local indices differ from skeleton indices.
        used = np.unique(ji)[::-1]
        lut = np.full(len(JOINTS), -1, np.int64)
        lut[used] = np.arange(len(used))
        ji, joints = lut[ji], [JOINTS[j] for j in used]
    authored = points
    if geom_bind is not None:
        # Author points so that p_authored @ G == skeleton-space points.
        g_inv = np.linalg.inv(np.asarray(_gf(geom_bind)))
        authored = transform(points, g_inv)
        if np.linalg.det(g_inv[:3, :3]) < 0:
            indices = reverse_polygons(counts, indices)   # stay outward-wound locally
    mesh = add_mesh(stage, path, authored, counts, indices)
    bind_mesh(stage, path, skeleton, ji, jw, joints=joints, geom_bind=geom_bind)
    return mesh


def make_character(stage_or_path=None, *, root="/Char", body_joints_subset=False,
                   body_geom_bind=None, garments=("Shirt",), skeleton_offset=None,
                   root_xform=None, split_body=False, rigid_head=False,
                   garment_group="Garments", rest_transforms=True):
    """Build the standard character.

    Layout: ``<root>`` SkelRoot, ``<root>/Skel`` Skeleton, ``<root>/Body/Torso``
    skinned body (plus ``<root>/Body/Arms`` with ``split_body``; plus a rigidly
    bound ``<root>/Body/Head`` box with ``rigid_head``), and one unbound tube
    garment per name under ``<root>/<garment_group>`` (an Xform).

    Parameters
    ----------
    stage_or_path : Usd.Stage, str, os.PathLike or None
        Existing stage, path of a new ``.usda`` file (saved before returning),
        or None for a new in-memory stage.
    root : str
        SkelRoot path.
    body_joints_subset : bool
        Author ``skel:joints`` on the body as a reordered subset of the skeleton.
    body_geom_bind : Gf.Matrix4d, (4, 4) or None
        Body geomBindTransform; authored points are pre-multiplied by its
        inverse (polygons reversed if it mirrors), so skeleton-space body
        points never change.
    garments : sequence of str, or mapping name -> xform (or None)
        Garments to add; a mapping gives each garment its own local transform.
    skeleton_offset : (3,) translation, (4, 4) or Gf.Matrix4d, optional
        Local transform of the Skeleton prim.
    root_xform : optional local transform of the SkelRoot.
    split_body : bool
        Add a second skinned body mesh on the same skeleton.
    rigid_head : bool
        Add a rigidly (constant) bound head mesh.
    rest_transforms : bool
        Author ``restTransforms`` on the skeleton.

    Returns
    -------
    Character
    """
    if stage_or_path is None or isinstance(stage_or_path, (str, os.PathLike)):
        stage = new_stage(stage_or_path)
    else:
        stage = stage_or_path
    skel_root = UsdSkel.Root.Define(stage, root)
    if root_xform is not None:
        set_xform(skel_root.GetPrim(), root_xform)
    if not stage.GetDefaultPrim() and Sdf.Path(root).pathElementCount == 1:
        stage.SetDefaultPrim(skel_root.GetPrim())
    skel_path = f"{root}/Skel"
    define_skeleton(stage, skel_path, xform=skeleton_offset, rest=rest_transforms)
    UsdGeom.Scope.Define(stage, f"{root}/Body")
    bodies = [f"{root}/Body/Torso"]
    add_body(stage, bodies[0], skel_path, *body_geometry(),
              subset=body_joints_subset, geom_bind=body_geom_bind)
    if split_body:
        bodies.append(f"{root}/Body/Arms")
        add_body(stage, bodies[1], skel_path, *arms_geometry(),
                  subset=body_joints_subset, geom_bind=body_geom_bind)
    rigid = []
    if rigid_head:
        rigid.append(f"{root}/Body/Head")
        add_mesh(stage, rigid[0], *box(JOINT_POSITIONS[HEAD] + (0, 0.1, 0), (0.2, 0.2, 0.2)))
        bind_mesh(stage, rigid[0], skel_path, [[HEAD]], [[1.0]], constant=True)
    xforms = garments if isinstance(garments, dict) else {name: None for name in garments}
    paths = []
    for i, (name, xf) in enumerate(xforms.items()):
        paths.append(f"{root}/{garment_group}/{name}")
        add_garment(stage, paths[-1], *garment_geometry(i), xform=xf, skeleton=skel_path)
    if isinstance(stage_or_path, (str, os.PathLike)):
        stage.GetRootLayer().Save()
    return Character(stage, root, skel_path, tuple(bodies), tuple(paths), tuple(rigid))


# ---------------------------------------------------------------------------
# layer composition


def _garment_layer(path, prim_name, child=None, points_offset=(0, 0, 0), index=0):
    """Write an asset layer holding one garment (optionally below an Xform group)."""
    asset = new_stage()
    top = f"/{prim_name}"
    if child:
        UsdGeom.Xform.Define(asset, top)
    points, counts, indices = garment_geometry(index)
    add_mesh(asset, f"{top}/{child}" if child else top,
             points - np.asarray(points_offset, float), counts, indices)
    asset.SetDefaultPrim(asset.GetPrimAtPath(top))
    # Export picks the file format from the extension (.usdc stays binary).
    asset.GetRootLayer().Export(os.fspath(path))


def write_layer_composition(tmpdir):
    """Write a shot whose garments come from four kinds of composition arcs.

    Files (all in ``tmpdir``): ``shot.usda`` (root layer: SkelRoot ``/Char`` with
    SkelBindingAPI and ``skel:skeleton`` so referenced garments inherit it;
    ``/Char/Garments`` Xform holding the arcs), ``body.usda`` (sublayer:
    skeleton + skinned body), ``pants_sub.usda`` (sublayer: garment ``Pants``),
    ``shirt.usda`` (referenced at ``/Char/Garments/Shirt``), ``hat.usdc``
    (payload ``/HatAsset`` at ``/Char/Garments/HatGrp``, garment child ``Hat``)
    and ``jacket.usda`` (referenced at ``/Char/Garments/Jacket``, which carries
    its own translate in the root layer; the asset's points are pre-shifted so
    it still lines up with the body).

    Garment points are authored in skeleton space (skeleton and SkelRoot have
    identity transforms), so every garment lines up with the body.

    Returns
    -------
    LayerCase
    """
    d = os.fspath(tmpdir)
    files = {k: os.path.join(d, f) for k, f in (
        ("shot", "shot.usda"), ("body", "body.usda"), ("pants", "pants_sub.usda"),
        ("shirt", "shirt.usda"), ("hat", "hat.usdc"), ("jacket", "jacket.usda"))}
    body = make_character(files["body"], garments=())
    pants = new_stage(files["pants"])
    UsdGeom.Xform.Define(pants, "/Char/Garments")
    pants.OverridePrim("/Char")
    add_mesh(pants, "/Char/Garments/Pants", *garment_geometry(1))
    pants.GetRootLayer().Save()
    _garment_layer(files["shirt"], "Shirt")
    _garment_layer(files["hat"], "HatAsset", child="Hat", index=2)
    offset = np.array([0.0, 0.0, 0.3])
    _garment_layer(files["jacket"], "Jacket", points_offset=offset, index=3)

    shot = new_stage(files["shot"])
    shot.GetRootLayer().subLayerPaths = ["./pants_sub.usda", "./body.usda"]
    root = shot.OverridePrim("/Char")
    UsdSkel.BindingAPI.Apply(root).CreateSkeletonRel().SetTargets([Sdf.Path(body.skeleton)])
    UsdGeom.Xform.Define(shot, "/Char/Garments")
    # Typeless defs on the referencing side, so the asset's own type (Mesh, Xform) wins.
    shot.DefinePrim("/Char/Garments/Shirt").GetReferences().AddReference("./shirt.usda")
    shot.DefinePrim("/Char/Garments/HatGrp").GetPayloads().AddPayload("./hat.usdc")
    jacket = shot.DefinePrim("/Char/Garments/Jacket")
    jacket.GetReferences().AddReference("./jacket.usda")
    set_xform(jacket, offset)
    shot.SetDefaultPrim(root)
    shot.GetRootLayer().Save()
    garments = {"Pants": "/Char/Garments/Pants", "Shirt": "/Char/Garments/Shirt",
                "Hat": "/Char/Garments/HatGrp/Hat", "Jacket": "/Char/Garments/Jacket"}
    return LayerCase(files["shot"], files, "/Char", body.skeleton, body.bodies[0], garments)


# ---------------------------------------------------------------------------
# up axis


#: Row-vector rotation taking +Y up to +Z up (+90 degrees about X): (x, y, z) -> (x, -z, y).
Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def make_z_up(stage):
    """Turn a character authored +Y up (identity prim transforms) into a native +Z-up one.

    Every Mesh's points (and authored normals) and every Skeleton's bind transforms
    are rotated by :data:`Y_TO_Z` (rest transforms derived again), and the stage's
    ``upAxis`` becomes Z: the character now stands along +Z and faces -Y, in
    skeleton space as in the world.

    Parameters
    ----------
    stage : Usd.Stage
        Edited in its current edit target.
    """
    R4 = np.eye(4)
    R4[:3, :3] = Y_TO_Z
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            for name in ("points", "normals", "primvars:normals"):
                attr = prim.GetAttribute(name)
                value = attr.Get() if attr else None
                if value is not None:
                    rotated = (np.asarray(value, np.float64) @ Y_TO_Z).astype(np.float32)
                    attr.Set(type(value).FromNumpy(rotated))
        elif prim.IsA(UsdSkel.Skeleton):
            skel = UsdSkel.Skeleton(prim)
            bind = np.asarray(skel.GetBindTransformsAttr().Get(), np.float64) @ R4
            bind = Vt.Matrix4dArray([Gf.Matrix4d(m.tolist()) for m in bind])
            skel.GetBindTransformsAttr().Set(bind)
            topology = UsdSkel.Topology(list(skel.GetJointsAttr().Get()))
            skel.GetRestTransformsAttr().Set(UsdSkel.ComputeJointLocalTransforms(topology, bind))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
