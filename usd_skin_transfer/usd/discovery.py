"""Find bodies and garments on a stage, the way UsdSkel consumers see them.

:mod:`.classification` sorts every Mesh under each SkelRoot into bodies, rigid
meshes and garments; this module narrows that to the prims the user named and
plans one :class:`CharacterPlan` per (SkelRoot, Skeleton).

A garment's skeleton, when a SkelRoot holds bodies of several skeletons: the
one its inherited ``skel:skeleton`` names, if that skeleton has bodies (a named one without
bodies is overridden with a warning: weights come only from a skeleton's bodies); else
the one whose body shares the deepest common ancestor with the garment, then
the one fewest namespace steps away; remaining ties go to the first skeleton
path in sorted order (logged).

Descriptors carry paths only; :mod:`meshdata` reads the arrays.
"""

import dataclasses
import logging

from pxr import Sdf, UsdGeom, UsdSkel

from ..errors import DiscoveryError, prim_message
from .classification import broken_reason, nearest_skel_root, scan

logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class GarmentDescriptor:
    """A garment to bind: prim path, its SkelRoot and the Skeleton to bind to."""

    path: str
    skel_root: str
    skeleton: str
    already_bound: bool


@dataclasses.dataclass(frozen=True)
class CharacterPlan:
    """One source (bodies on one Skeleton under one SkelRoot) and its garments."""

    skel_root: str
    skeleton: str
    bodies: tuple
    garments: tuple
    rigid: tuple


def _check_named(stage, paths, what):
    """Named prims must exist, be Meshes and live under a SkelRoot."""
    for path in paths:
        prim = stage.GetPrimAtPath(path)
        if not prim:
            raise DiscoveryError(prim_message(path, f"{what} prim does not exist on the stage"))
        if not prim.IsA(UsdGeom.Mesh):
            raise DiscoveryError(prim_message(path, (
                f"{what} must be a Mesh, this prim is a '{prim.GetTypeName() or 'typeless'}'")))
        if nearest_skel_root(prim) is None:
            raise DiscoveryError(prim_message(path, f"{what} is not under any SkelRoot"))


def _normalise_paths(paths):
    if paths is None:
        return None
    if isinstance(paths, (str, Sdf.Path)):
        paths = [paths]
    return [str(Sdf.Path(str(p))) for p in paths]


def _narrow_bodies(roots, bodies):
    """Keep only the named bodies (and the skeletons/roots that still have one)."""
    wanted = set(bodies)
    found = {p for r in roots.values() for ps in r.bodies.values() for p in ps}
    for path in bodies:
        if path not in found:
            raise DiscoveryError(prim_message(path, (
                "is not a skinned body: UsdSkel finds no vertex-interpolated joint "
                "influences bound to a Skeleton on it")))
    for root in roots.values():
        root.bodies = {s: [p for p in ps if p in wanted] for s, ps in root.bodies.items()}
        root.bodies = {s: ps for s, ps in root.bodies.items() if ps}
    return {k: r for k, r in roots.items() if r.bodies}


def _bodies_named_as_garments(roots, garments, bodies):
    """A skinned body named as a garment is re-bound on request: it becomes an
    already-bound garment and stops being a source."""
    clash = set(garments) & set(bodies or ())
    if clash:
        raise DiscoveryError(prim_message(sorted(clash)[0], "is named both as body and as garment"))
    wanted = set(garments)
    for root in roots.values():
        for skel, paths in list(root.bodies.items()):
            for path in [p for p in paths if p in wanted]:
                paths.remove(path)
                root.bound[path] = skel
                root.garments.append(path)
                logger.info("%s", prim_message(path, "skinned body named as garment; not a source"))
        root.bodies = {s: ps for s, ps in root.bodies.items() if ps}


def _narrow_garments(stage, roots, garments):
    """Keep only the named garments; a named rigid mesh is an error."""
    by_path = {g: r for r in roots.values() for g in r.garments}
    for path in garments:
        if path in by_path:
            continue
        root = nearest_skel_root(stage.GetPrimAtPath(path))
        why = "is rigidly bound (constant joint influences), not a garment; it is never modified"
        if str(root.GetPath()) not in roots:
            why = f"is under <{root.GetPath()}>, which holds none of the chosen bodies"
        raise DiscoveryError(prim_message(path, why))
    wanted = set(garments)
    for root in roots.values():
        root.garments = [g for g in root.garments if g in wanted]


def _check_reachable(stage, garment, skel_root):
    """A garment UsdSkel would never find after binding is an error now, not later."""
    prim = stage.GetPrimAtPath(garment).GetParent()
    while prim and str(prim.GetPath()) != skel_root:
        if not prim.IsA(UsdGeom.Imageable):
            raise DiscoveryError(prim_message(garment, (
                f"is below the typeless prim <{prim.GetPath()}>; UsdSkel stops at "
                "non-Imageable prims, so a binding there would be ignored. "
                "Give it a type (Xform or Scope)")))
        if UsdSkel.IsSkinnablePrim(prim):
            raise DiscoveryError(prim_message(garment, (
                f"is nested under the gprim <{prim.GetPath()}>; UsdSkel never looks "
                "below a skinnable prim, so a binding there would be ignored")))
        prim = prim.GetParent()


def _no_body_message(stage, garment, root):
    hints = [broken_reason(stage, p) for p in root.broken]
    hint = ("; " + "; ".join(hints)) if hints else (
        ": no Mesh with SkelBindingAPI, skel:skeleton and vertex joint influences")
    return prim_message(garment, f"no skinned body found under <{root.path}>{hint}")


def _closeness(garment, body):
    """Sort key: deeper common ancestor first, then fewer namespace steps apart."""
    pa, pb = Sdf.Path(garment).GetPrefixes(), Sdf.Path(body).GetPrefixes()
    common = sum(1 for x, y in zip(pa, pb) if x == y)
    return (-common, len(pa) + len(pb) - 2 * common)


def _choose_skeleton(stage, garment, root):
    """Skeleton for ``garment`` among the skeletons of ``root``'s bodies (see module doc).

    A ``skel:skeleton`` the garment names or inherits that no body is bound to is
    overridden, with a warning: weights can only come from a skeleton's bodies.
    """
    inherited = UsdSkel.BindingAPI(stage.GetPrimAtPath(garment)).GetInheritedSkeleton()
    named = str(inherited.GetPath()) if inherited else None
    choice = _skeleton_with_bodies(garment, root, named)
    if named is not None and named not in root.bodies:
        logger.warning("%s", prim_message(garment, (
            f"its skel:skeleton <{named}> has no skinned body to take weights from; "
            f"bound to <{choice}> instead")))
    return choice


def _skeleton_with_bodies(garment, root, named):
    skeletons = sorted(root.bodies)
    if len(skeletons) == 1:
        return skeletons[0]
    bound = root.bound.get(garment)
    if bound in root.bodies:
        return bound
    if named in root.bodies:
        return named
    key = {s: min(_closeness(garment, b) for b in root.bodies[s]) for s in skeletons}
    choice = min(skeletons, key=lambda s: (key[s], s))
    logger.info("%s", prim_message(garment, f"several skeletons under <{root.path}>; chose <{choice}>"))
    return choice


def _plans_for_root(stage, root):
    garments = {}
    for garment in root.garments:
        if not root.bodies:
            raise DiscoveryError(_no_body_message(stage, garment, root))
        _check_reachable(stage, garment, root.path)
        skel = _choose_skeleton(stage, garment, root)
        desc = GarmentDescriptor(garment, root.path, skel, garment in root.bound)
        garments.setdefault(skel, []).append(desc)
    return [CharacterPlan(root.path, skel, tuple(root.bodies[skel]), tuple(garments[skel]),
                          tuple(root.rigid.get(skel, ())))
            for skel in sorted(garments)]


def discover(stage, *, garments=None, bodies=None):
    """Find every garment to bind and the body it takes weights from.

    Parameters
    ----------
    stage : Usd.Stage
        Opened with payloads loaded (``Usd.Stage.LoadAll``, the default).
    garments : iterable of str, optional
        Prim paths narrowing the garments (CLI ``--garment``).
    bodies : iterable of str, optional
        Prim paths narrowing the source bodies (CLI ``--body``).

    Returns
    -------
    plans : list of CharacterPlan
        One per (SkelRoot, Skeleton) that has at least one garment, sorted by
        SkelRoot then Skeleton path; plans without garments are omitted.

    Raises
    ------
    DiscoveryError
        A named prim does not exist, is not a Mesh, is outside every SkelRoot,
        or is not a body / garment (a rigid mesh is neither; a skinned body
        named as a garment becomes an already-bound garment); a garment's
        SkelRoot holds no skinned body;
        a garment sits below a typeless prim or a gprim (UsdSkel would never
        find its binding).
    """
    garments, bodies = _normalise_paths(garments), _normalise_paths(bodies)
    _check_named(stage, bodies or (), "body")
    _check_named(stage, garments or (), "garment")
    roots = scan(stage)
    if garments is not None:
        _bodies_named_as_garments(roots, garments, bodies)
    if bodies is not None:
        roots = _narrow_bodies(roots, bodies)
    if garments is not None:
        _narrow_garments(stage, roots, garments)
    plans = []
    for path in sorted(roots):
        plans.extend(_plans_for_root(stage, roots[path]))
    logger.debug("discovered %d plan(s), %d garment(s)", len(plans),
                 sum(len(p.garments) for p in plans))
    return plans
