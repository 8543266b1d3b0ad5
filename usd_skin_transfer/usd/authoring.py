"""Author a garment's UsdSkel binding, in its own layer or in an overlay.

Everything here writes *in memory* only; saving is the pipeline's job so it can
stay all-or-nothing. Two placements:

* in place: each garment's binding goes to the layer that *defines* the garment,
  through a node-aware edit target (:mod:`.edit_targets`) so referenced and
  payloaded assets are edited at their own paths;
* overlay: everything goes to one new layer that sublayers the input
  (:mod:`.overlay` creates it).

Relationship targets cannot be mapped into a referenced layer, so
``skel:skeleton`` is authored where it maps, else inherited from an ancestor,
else in the layer stack that introduces the arc.
"""

import dataclasses
import logging
import os

import numpy as np
from pxr import Gf, Sdf, Usd, UsdSkel, Vt

from ..errors import AuthoringError, prim_message
from .edit_targets import composition_targets, defining_edit_target
from .schema_definition import CUSTOM_DATA_KEY

log = logging.getLogger(__name__)

@dataclasses.dataclass(frozen=True)
class GarmentBinding:
    """What to author on one garment.

    Attributes
    ----------
    path : str
        Garment prim path on the composed stage.
    skeleton : str
        Path of the Skeleton to bind to.
    joints : tuple of str
        The skeleton's full joint list (authored as ``skel:joints``).
    indices : np.ndarray
        (n, K) int joint indices into ``joints``.
    weights : np.ndarray
        (n, K) float weights, rows summing to 1.
    geom_bind : np.ndarray
        (4, 4) garment-local -> skeleton space, row-vector convention.
    skinning_method : str
        ``classicLinear`` or ``dualQuaternion`` (the body's).
    custom_data : dict
        Recorded under ``customData[CUSTOM_DATA_KEY]``.
    """

    path: str
    skeleton: str
    joints: tuple
    indices: np.ndarray
    weights: np.ndarray
    geom_bind: np.ndarray
    skinning_method: str
    custom_data: dict


@dataclasses.dataclass(frozen=True)
class AuthoredBinding:
    """Where a binding went.

    Attributes
    ----------
    path : str
        Garment prim path.
    layer : str
        Identifier of the layer holding the influences.
    skeleton_layer : str or None
        Layer where ``skel:skeleton`` was authored; None when inherited.
    layers : tuple of str
        Every layer identifier this binding dirtied.
    """

    path: str
    layer: str
    skeleton_layer: object
    layers: tuple


def _inherits_skeleton(prim, skeleton):
    parent = prim.GetParent()
    if not parent or parent.IsPseudoRoot():
        return False
    inherited = UsdSkel.BindingAPI(parent).GetInheritedSkeleton()
    return bool(inherited) and str(inherited.GetPath()) == skeleton


def _maps(edit_target, *paths):
    return all(not edit_target.MapToSpecPath(Sdf.Path(p)).isEmpty for p in paths)


def _author_skeleton(stage, prim, skeleton, edit_target):
    """Author ``skel:skeleton`` where it maps; returns the layer identifier or None if inherited."""
    if not _maps(edit_target, skeleton) and _inherits_skeleton(prim, skeleton):
        return None
    candidates = [edit_target] + composition_targets(prim)[1:]
    for target in candidates:
        if _maps(target, skeleton, str(prim.GetPath())):
            with Usd.EditContext(stage, target):
                api = UsdSkel.BindingAPI.Apply(prim)
                api.CreateSkeletonRel().SetTargets([Sdf.Path(skeleton)])
            return target.GetLayer().identifier
    raise AuthoringError(prim_message(prim.GetPath(), f"cannot author skel:skeleton -> <{skeleton}> "
                                      "in any layer it maps into; use an overlay (-o)"))


def _influence_arrays(indices, weights):
    """Flat Vt arrays sorted by descending weight per point."""
    k = indices.shape[1]
    ji = Vt.IntArray.FromNumpy(np.ascontiguousarray(indices, dtype=np.int32).reshape(-1))
    jw = Vt.FloatArray.FromNumpy(np.ascontiguousarray(weights, dtype=np.float32).reshape(-1))
    UsdSkel.SortInfluences(ji, jw, k)
    return ji, jw


def _author_influences(api, binding):
    n, k = binding.indices.shape
    ji, jw = _influence_arrays(binding.indices, binding.weights)
    api.CreateJointIndicesPrimvar(False, k).Set(ji)
    api.CreateJointWeightsPrimvar(False, k).Set(jw)
    api.CreateGeomBindTransformAttr(Gf.Matrix4d(np.asarray(binding.geom_bind, float).tolist()))
    api.CreateJointsAttr(Vt.TokenArray(list(binding.joints)))
    api.CreateSkinningMethodAttr(binding.skinning_method)


def instance_problem(prim):
    """Why nothing can be authored on ``prim`` because it lies inside an instance, or None.

    USD refuses any edit of an instance proxy, in every layer.
    """
    if not prim.IsInstanceProxy():
        return None
    root = prim
    while root and not root.IsInstance():
        root = root.GetParent()
    return f"is inside the instance <{root.GetPath() if root else '?'}>, where nothing can be authored"


def author_binding(stage, binding, edit_target=None):
    """Author ``binding`` on ``stage`` (in memory).

    Parameters
    ----------
    stage : Usd.Stage
    binding : GarmentBinding
    edit_target : Usd.EditTarget, optional
        The overlay's target; default: the garment's defining layer.

    Returns
    -------
    AuthoredBinding

    Raises
    ------
    AuthoringError
        The garment's defining layer cannot be found, or the skeleton cannot be targeted.
    """
    prim = stage.GetPrimAtPath(binding.path)
    if not prim:
        raise AuthoringError(prim_message(binding.path, "no such prim"))
    problem = instance_problem(prim)
    if problem:
        raise AuthoringError(prim_message(binding.path, problem))
    target = edit_target or defining_edit_target(prim)
    if target is None or not _maps(target, binding.path):
        raise AuthoringError(prim_message(binding.path, "cannot find the layer defining it; use -o"))
    with Usd.EditContext(stage, target):
        api = UsdSkel.BindingAPI.Apply(prim)
        _author_influences(api, binding)
        prim.SetCustomDataByKey(CUSTOM_DATA_KEY, binding.custom_data)
    skel_layer = _author_skeleton(stage, prim, binding.skeleton, target)
    layer = target.GetLayer().identifier
    layers = tuple(dict.fromkeys(x for x in (layer, skel_layer) if x))
    log.debug("authored %s into %s (skeleton: %s)", binding.path, layer, skel_layer or "inherited")
    return AuthoredBinding(binding.path, layer, skel_layer, layers)


_CHECKED_PROPERTIES = ("primvars:skel:jointIndices", "primvars:skel:jointWeights",
                       "primvars:skel:geomBindTransform", "skel:joints")


def shadowing_problems(stage, authored, skeleton):
    """Check that the composed stage shows what was authored.

    Parameters
    ----------
    stage : Usd.Stage
    authored : AuthoredBinding
    skeleton : str
        Expected skeleton path.

    Returns
    -------
    list of str
        Messages, empty when nothing stronger hides the binding.
    """
    prim = stage.GetPrimAtPath(authored.path)
    problems = []
    if not prim.HasAPI(UsdSkel.BindingAPI):
        problems.append("SkelBindingAPI removed by a stronger apiSchemas opinion")
    for name in _CHECKED_PROPERTIES:
        stack = prim.GetAttribute(name).GetPropertyStack(Usd.TimeCode.Default())
        if not stack or stack[0].layer.identifier != authored.layer:
            where = stack[0].layer.identifier if stack else "nowhere"
            problems.append(f"{name} shadowed by {os.path.basename(where)}")
    inherited = UsdSkel.BindingAPI(prim).GetInheritedSkeleton()
    if not inherited or str(inherited.GetPath()) != skeleton:
        problems.append(f"skel:skeleton does not resolve to <{skeleton}>")
    return [prim_message(authored.path, p) for p in problems]
