"""A Skeleton, and any prim's points, at bind time.

UsdSkel skins into the Skeleton's space at bind time (``../shared/notes/usdskel.md``,
note 1.4). The bind time of a prim is ``Default`` when the attribute has a default
value, else ``EarliestTime``: an asset exported with only time samples still binds.
:func:`read_skeleton` reads the joints, their topology and the bind and rest
transforms; :mod:`.meshdata` reads bodies and garments into the same space.
"""

import dataclasses
import logging

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from ..errors import BindingError, prim_message

logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class SkeletonInfo:
    """A Skeleton at bind time (row-vector matrices, float64).

    ``bind_transforms`` (J,4,4) skeleton space; ``rest_local`` (J,4,4) joint
    local; ``parents`` (J,) int with -1 for roots; ``skel_to_world`` (4,4);
    ``up`` (3,) the stage's up axis in skeleton space (unit).
    """

    path: str
    joints: tuple
    parents: np.ndarray
    bind_transforms: np.ndarray
    rest_local: np.ndarray
    skel_to_world: np.ndarray
    up: np.ndarray = None


def bind_time(attr):
    """``Default`` if ``attr`` has a default value, else ``EarliestTime``.

    Parameters
    ----------
    attr : Usd.Attribute

    Returns
    -------
    Usd.TimeCode
    """
    if attr.Get(Usd.TimeCode.Default()) is not None:
        return Usd.TimeCode.Default()
    return Usd.TimeCode.EarliestTime()


def _only_sampled(attr):
    return attr.Get(Usd.TimeCode.Default()) is None and attr.GetNumTimeSamples() > 0


def placement_time(prim):
    """When a prim's transforms are read at rest: ``Default``, or ``EarliestTime`` when a
    transform placing it (its own or an ancestor's) holds only time samples.

    At ``Default`` a transform with only samples has no value, so a garment keyed from
    frame 1 would be bound where it never is. Its points are read at their own
    :func:`bind_time` (:func:`bind_points`): a rest default beside a cache's samples
    stays the rest.

    Parameters
    ----------
    prim : Usd.Prim
        A Mesh (any ``UsdGeom.PointBased``).

    Returns
    -------
    Usd.TimeCode
    """
    attrs = []
    placing = prim
    while placing and not placing.IsPseudoRoot():
        if placing.IsA(UsdGeom.Xformable):
            attrs += [op.GetAttr() for op in UsdGeom.Xformable(placing).GetOrderedXformOps()]
        placing = placing.GetParent()
    if any(_only_sampled(attr) for attr in attrs):
        return Usd.TimeCode.EarliestTime()
    return Usd.TimeCode.Default()


def bind_points(prim):
    """A point-based prim's points at their rest time.

    Parameters
    ----------
    prim : Usd.Prim
        A Mesh (any ``UsdGeom.PointBased``).

    Returns
    -------
    time : Usd.TimeCode
        :func:`bind_time` of its points.
    points : Vt.Vec3fArray or None
        None when no value is authored (or it is blocked).
    """
    attr = UsdGeom.PointBased(prim).GetPointsAttr()
    time = bind_time(attr)
    return time, attr.Get(time)


def gf_matrix(gf):
    """A Gf matrix as a (4,4) float64 array (row vectors, as USD stores it)."""
    return np.array(gf, dtype=np.float64).reshape(4, 4)


def gf_matrices(vt, n):
    """A Vt matrix array of ``n`` as an (n,4,4) float64 array."""
    arr = np.array(vt, dtype=np.float64)
    return arr.reshape(n, 4, 4)


def read_skeleton(stage, skeleton_path):
    """Read a Skeleton's joints, topology and bind/rest transforms.

    Parameters
    ----------
    stage : Usd.Stage
    skeleton_path : str

    Returns
    -------
    SkeletonInfo
        ``rest_local`` is derived from ``bind_transforms`` when
        ``restTransforms`` is missing or of the wrong length.

    Raises
    ------
    BindingError
        Not a Skeleton, no joints, invalid topology, or ``bindTransforms`` not
        one per joint.
    """
    prim = stage.GetPrimAtPath(skeleton_path)
    if not prim or not prim.IsA(UsdSkel.Skeleton):
        raise BindingError(prim_message(skeleton_path, "is not a Skeleton prim"))
    skel = UsdSkel.Skeleton(prim)
    joints = tuple(str(j) for j in (skel.GetJointsAttr().Get() or ()))
    if not joints:
        raise BindingError(prim_message(skeleton_path, "Skeleton has no joints"))
    topology = UsdSkel.Topology(list(joints))
    ok, why = topology.Validate()
    if not ok:
        raise BindingError(prim_message(skeleton_path, f"invalid joint topology: {why}"))
    bind_attr = skel.GetBindTransformsAttr()
    t = bind_time(bind_attr)
    bind = bind_attr.Get(t)
    if bind is None or len(bind) != len(joints):
        raise BindingError(prim_message(skeleton_path, (
            f"bindTransforms has {0 if bind is None else len(bind)} matrices "
            f"for {len(joints)} joints")))
    rest = skel.GetRestTransformsAttr().Get(t)
    if rest is None or len(rest) != len(joints):
        if rest is not None:
            logger.warning("%s", prim_message(skeleton_path, (
                f"restTransforms has {len(rest)} matrices for {len(joints)} joints; "
                "deriving rest from bind")))
        rest = UsdSkel.ComputeJointLocalTransforms(topology, bind)
    skel_to_world = gf_matrix(skel.ComputeLocalToWorldTransform(t))
    return SkeletonInfo(
        path=str(prim.GetPath()),
        joints=joints,
        parents=np.array(topology.GetParentIndices(), dtype=np.int64),
        bind_transforms=gf_matrices(bind, len(joints)),
        rest_local=gf_matrices(rest, len(joints)),
        skel_to_world=skel_to_world,
        up=_stage_up(stage, skel_to_world),
    )


def _stage_up(stage, skel_to_world):
    """The stage's up axis as a unit skeleton-space direction (row vectors: d_world = d · S)."""
    world = np.eye(3)[2 if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else 1]
    local = world @ np.linalg.pinv(skel_to_world[:3, :3])
    norm = np.linalg.norm(local)
    return local / norm if norm > 1e-12 else world
