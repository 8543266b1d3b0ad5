"""Classify every Mesh under each SkelRoot the way UsdSkel consumers see it.

Bindings are discovered with ``UsdSkel.Cache`` (what imaging, BakeSkinning and
DCC importers use), so whatever we call a body is a body everywhere. Rules:

* **body**: a Mesh under a SkelRoot that the Cache binds with vertex-interpolated
  joint influences; several bodies on one Skeleton form one source.
* **rigid**: a Mesh bound with constant interpolation; listed, never a source,
  never modified.
* **garment**: any other Mesh under the SkelRoot (no joint influences), or a mesh
  our tool bound before (customData ``usdSkinTransfer`` or ``SkinTransferAPI``
  applied) — those are ``bound`` when the Cache finds their binding.
* **broken**: an unmarked Mesh with joint influences UsdSkel cannot use; neither
  a body nor a garment, so somebody's skinning is never overwritten.
* Meshes outside every SkelRoot are ignored; nested SkelRoots own their meshes.
"""

import dataclasses
import logging

from pxr import Usd, UsdGeom, UsdSkel

from ..errors import prim_message
from .schema_definition import API_NAME, CUSTOM_DATA_KEY

logger = logging.getLogger(__name__)


@dataclasses.dataclass
class SkelRootContents:
    """What one SkelRoot holds, by classification (mesh paths, in traversal order)."""

    path: str
    bodies: dict = dataclasses.field(default_factory=dict)    # skeleton -> [mesh paths]
    rigid: dict = dataclasses.field(default_factory=dict)     # skeleton -> [mesh paths]
    bound: dict = dataclasses.field(default_factory=dict)     # our garment path -> skeleton
    garments: list = dataclasses.field(default_factory=list)  # all garment paths, in order
    broken: list = dataclasses.field(default_factory=list)    # skinned-looking, unusable


def _predicate():
    return Usd.TraverseInstanceProxies()


def is_marked_garment(prim):
    """True if ``prim`` is a garment by our marks (customData or SkinTransferAPI).

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    bool
    """
    if prim.GetCustomDataByKey(CUSTOM_DATA_KEY) is not None:
        return True
    if API_NAME in prim.GetAppliedSchemas():
        return True
    # Without our plugin registered the token survives only in the list op.
    listop = prim.GetMetadata("apiSchemas")
    return listop is not None and API_NAME in listop.GetAddedOrExplicitItems()


def nearest_skel_root(prim):
    """The nearest SkelRoot at or above ``prim``, or None.

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    Usd.Prim or None
    """
    while prim and not prim.IsPseudoRoot():
        if prim.IsA(UsdSkel.Root):
            return prim
        prim = prim.GetParent()
    return None


def _skel_roots(stage):
    return [p for p in Usd.PrimRange.Stage(stage, _predicate()) if p.IsA(UsdSkel.Root)]


def _classify_bindings(stage, root):
    """Fill ``root.bodies/rigid/bound`` from the Cache's bindings under it."""
    cache = UsdSkel.Cache()
    skel_root = UsdSkel.Root(stage.GetPrimAtPath(root.path))
    cache.Populate(skel_root, _predicate())
    for binding in cache.ComputeSkelBindings(skel_root, _predicate()):
        skel = str(binding.GetSkeleton().GetPrim().GetPath())
        for query in binding.GetSkinningTargets():
            prim = query.GetPrim()
            if not prim.IsA(UsdGeom.Mesh) or nearest_skel_root(prim).GetPath() != root.path:
                continue
            path = str(prim.GetPath())
            if is_marked_garment(prim):
                if query.HasJointInfluences():
                    root.bound[path] = skel
            elif query.HasJointInfluences():
                kind = root.rigid if query.IsRigidlyDeformed() else root.bodies
                kind.setdefault(skel, []).append(path)


def has_authored_influences(prim):
    """Whether ``prim`` has joint indices authored (usable by UsdSkel or not)."""
    attr = prim.GetAttribute("primvars:skel:jointIndices")
    return bool(attr) and attr.HasAuthoredValue()


def _collect_garments(stage, root):
    """Every Mesh owned by ``root`` that is neither a body nor rigid.

    An unmarked mesh with authored joint influences that UsdSkel cannot use
    (no Skeleton, no SkelBindingAPI, bad interpolation) is a broken body, not
    a garment: it is set aside, so we never overwrite somebody's skinning.
    """
    taken = {p for group in (root.bodies, root.rigid) for paths in group.values() for p in paths}
    for prim in Usd.PrimRange(stage.GetPrimAtPath(root.path), _predicate()):
        if not prim.IsA(UsdGeom.Mesh) or nearest_skel_root(prim).GetPath() != root.path:
            continue
        path = str(prim.GetPath())
        if path in taken:
            continue
        if has_authored_influences(prim) and not is_marked_garment(prim):
            logger.warning("%s", prim_message(path, (
                "has joint influences UsdSkel cannot use; neither a body nor a garment")))
            root.broken.append(path)
        else:
            root.garments.append(path)


def scan(stage):
    """Classify every Mesh under every SkelRoot of ``stage``.

    Parameters
    ----------
    stage : Usd.Stage

    Returns
    -------
    dict
        SkelRoot path -> :class:`SkelRootContents`, in traversal order.
    """
    roots = {}
    for prim in _skel_roots(stage):
        root = SkelRootContents(str(prim.GetPath()))
        _classify_bindings(stage, root)
        _collect_garments(stage, root)
        roots[root.path] = root
    return roots


def broken_reason(stage, path):
    """Why the broken body at ``path`` is unusable, as ``"<path> ..."``.

    Parameters
    ----------
    stage : Usd.Stage
    path : str

    Returns
    -------
    str
    """
    prim = stage.GetPrimAtPath(path)
    targets = UsdSkel.BindingAPI(prim).GetSkeletonRel().GetTargets() if prim.HasAPI(
        UsdSkel.BindingAPI) else []
    for target in targets:
        skel = stage.GetPrimAtPath(target)
        if not skel or not skel.IsA(UsdSkel.Skeleton):
            return f"<{path}> skel:skeleton targets <{target}>, which is not a Skeleton"
    if not prim.HasAPI(UsdSkel.BindingAPI):
        return f"<{path}> has joint influences but no SkelBindingAPI"
    return (f"<{path}> has joint influences but no usable skel:skeleton, or invalid "
            "interpolation / elementSize")
