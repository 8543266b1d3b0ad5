"""Read bodies and garments into numpy arrays in skeleton space (the skeleton: :mod:`.bind_pose`).

Everything the numeric core sees is in the Skeleton's space at bind time, the
space UsdSkel skins into (note 1.4): body points go through the body's own
``geomBindTransform``; garment points through ``G = W_garment · S⁻¹``, the very
matrix the garment's binding will carry. The bind time of a prim is
``Default`` when its points have a default value, else ``EarliestTime``.

All arrays are validated before they are returned; broken input raises
:class:`~.errors.MeshError` / :class:`~.errors.BindingError` naming the prim.
"""

import dataclasses
import logging

import numpy as np
import scipy.sparse
from pxr import Usd, UsdGeom, UsdSkel

from ..core import geometry
from ..errors import BindingError, MeshError, prim_message
from .bind_pose import bind_points, gf_matrix, placement_time
from .body_weights import read_weights, stacked_weights

logger = logging.getLogger(__name__)

DEFAULT_SKINNING_METHOD = "classicLinear"


@dataclasses.dataclass(frozen=True)
class BodyArrays:
    """All body meshes of one source as one surface in skeleton space.

    ``points`` (n,3) float64, ``triangles`` (m,3) int64, ``weights`` csr (n,J)
    float64 in skeleton joint order. ``offsets`` (len(paths)+1,) gives the
    first point of each mesh, so point ``i`` came from ``paths[k]`` with
    ``offsets[k] <= i < offsets[k+1]``.
    """

    paths: tuple
    points: np.ndarray
    triangles: np.ndarray
    weights: scipy.sparse.csr_matrix
    max_influences: int
    skinning_method: str
    offsets: tuple = ()


@dataclasses.dataclass(frozen=True)
class GarmentArrays:
    """A garment mesh: local and skeleton-space points, triangles, and ``G``.

    ``points_local`` / ``points`` (n,3) float64, ``triangles`` (m,3) int64 wound
    so normals point the same way as authored, ``geom_bind`` (4,4) maps
    garment-local to skeleton space (author it as ``geomBindTransform``).
    """

    path: str
    points_local: np.ndarray
    points: np.ndarray
    triangles: np.ndarray
    geom_bind: np.ndarray


# ---------------------------------------------------------------------------
# shared mesh reading


def _read_mesh(prim):
    """Validated points (n,3) float64, triangles (m,3) int64 and the bind time."""
    path = str(prim.GetPath())
    mesh = UsdGeom.Mesh(prim)
    t, points = bind_points(prim)
    if points is None:
        raise MeshError(prim_message(path, "mesh has no points"))
    points = np.array(points, dtype=np.float64).reshape(-1, 3)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get(t) or [], dtype=np.int64)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get(t) or [], dtype=np.int64)
    holes = np.array(mesh.GetHoleIndicesAttr().Get(t) or [], dtype=np.int64)
    geometry.validate_points(points, path)
    geometry.validate_topology(len(points), counts, indices, path, hole_indices=holes)
    triangles = geometry.triangulate(counts, indices, holes)
    return points, triangles, t


def _oriented(triangles, prim, matrix):
    """Flip winding for leftHanded meshes and mirroring transforms (each flips once)."""
    left = UsdGeom.Mesh(prim).GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
    mirrored = np.linalg.det(matrix[:3, :3]) < 0
    return geometry.flip_winding(triangles) if left != mirrored else triangles


# ---------------------------------------------------------------------------
# body


def _read_one_body(cache, prim, skeleton):
    path = str(prim.GetPath())
    query = cache.GetSkinningQuery(prim)
    if not query or not query.HasJointInfluences():
        raise BindingError(prim_message(path, "UsdSkel finds no joint influences on this body"))
    bound_to = UsdSkel.BindingAPI(prim).GetInheritedSkeleton()
    if bound_to and str(bound_to.GetPath()) != skeleton.path:
        # Its joint indices would be read against the wrong joint list.
        raise BindingError(prim_message(path, (
            f"is bound to <{bound_to.GetPath()}>, not to <{skeleton.path}>")))
    points, triangles, t = _read_mesh(prim)
    geom_bind = gf_matrix(query.GetGeomBindTransform(t))
    weights = read_weights(query, path, len(points), skeleton, t)
    method = str(query.GetSkinningMethod() or DEFAULT_SKINNING_METHOD)
    return (geometry.transform_points(points, geom_bind),
            _oriented(triangles, prim, geom_bind), weights, method)


def read_body(stage, plan, skeleton):
    """Read every body mesh of ``plan`` into one skeleton-space surface.

    Parameters
    ----------
    stage : Usd.Stage
    plan : discovery.CharacterPlan
    skeleton : SkeletonInfo
        The plan's skeleton (joint order of the weight columns).

    Returns
    -------
    BodyArrays
        ``points`` (n,3), ``triangles`` (m,3) with per-mesh offsets applied,
        ``weights`` csr (n,J) float64.

    Raises
    ------
    MeshError, BindingError
        Broken points/topology, no triangle on any body mesh, joint indices out of
        range, weight arrays of the wrong length, ``skel:joints`` naming joints not
        in the skeleton.
    """
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath(plan.skel_root)), Usd.TraverseInstanceProxies())
    parts = [_read_one_body(cache, stage.GetPrimAtPath(p), skeleton) for p in plan.bodies]
    sizes = [len(p[0]) for p in parts]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    methods = [p[3] for p in parts]
    if len(set(methods)) > 1:
        logger.warning("%s", prim_message(plan.bodies[0], (
            f"bodies on <{plan.skeleton}> use different skinning methods {sorted(set(methods))}; "
            f"using {methods[0]}")))
    if not any(len(p[1]) for p in parts):  # points with no face have no surface to copy from
        raise MeshError(prim_message(plan.bodies[0], "body has no triangles (every face is a hole, "
                                     "or has fewer than three points)"))
    weights = stacked_weights(plan.bodies, [p[2] for p in parts], plan.skeleton)
    row_nnz = np.diff(weights.indptr)
    return BodyArrays(
        paths=tuple(plan.bodies),
        points=np.vstack([p[0] for p in parts]),
        triangles=np.vstack([p[1] + off for p, off in zip(parts, offsets)]),
        weights=weights.astype(np.float64),
        max_influences=max(1, int(row_nnz.max(initial=0))),
        skinning_method=methods[0],
        offsets=tuple(int(o) for o in offsets),
    )


# ---------------------------------------------------------------------------
# garment


def has_points(prim):
    """Whether a mesh has any point at its bind time (an emptied placeholder or LOD has none).

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    bool
    """
    points = bind_points(prim)[1]
    return points is not None and len(points) > 0


def read_garment(stage, garment_path, skeleton):
    """Read a garment into skeleton space.

    Parameters
    ----------
    stage : Usd.Stage
    garment_path : str
    skeleton : SkeletonInfo

    Returns
    -------
    GarmentArrays
        ``geom_bind = W_garment(t) · S_skel(t)⁻¹`` (row-vector, (4,4)); ``points =
        points_local · geom_bind``; triangles flipped for leftHanded meshes and
        for mirroring ``geom_bind``.

    Raises
    ------
    MeshError
        Not a Mesh, NaN points, bad counts or indices.
    """
    prim = stage.GetPrimAtPath(garment_path)
    if not prim or not prim.IsA(UsdGeom.Mesh):
        raise MeshError(prim_message(garment_path, "garment is not a Mesh prim"))
    points, triangles, _ = _read_mesh(prim)
    skel_prim = stage.GetPrimAtPath(skeleton.path)
    t = placement_time(prim)
    geom_bind = gf_matrix(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t)
                        * UsdGeom.Xformable(skel_prim).ComputeLocalToWorldTransform(t).GetInverse())
    return GarmentArrays(
        path=str(prim.GetPath()),
        points_local=points,
        points=geometry.transform_points(points, geom_bind),
        triangles=_oriented(triangles, prim, geom_bind),
        geom_bind=geom_bind,
    )
