"""Check authored bindings on the composed stage, the way consumers will read them.

Shipped validators do not check index range, sizes, weight sums or the
geomBindTransform (note 6), so besides ``pxr.UsdValidation`` every garment is
re-read through ``UsdSkel.Cache`` and skinned at bind pose by UsdSkel itself:
the result, taken to world space by the skeleton's local-to-world, must land
on the garment's own world-space points.
"""

import dataclasses
import logging

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

from ..core.geometry import transform_points
from ..errors import prim_message
from ..settings import TOLERANCES
from .bind_pose import bind_points, placement_time

log = logging.getLogger(__name__)

#: UsdValidation keywords run on every garment.
VALIDATION_KEYWORDS = ("UsdSkelValidators", "UsdGeomValidators", "UsdCoreValidators")


@dataclasses.dataclass(frozen=True)
class Finding:
    """One problem found on one garment.

    Attributes
    ----------
    path : str
        Garment prim path.
    check : str
        Which check failed (``cache``, ``influences``, ``bind-pose``, ``validation:<id>``).
    message : str
        ``"<path>: what"``.
    """

    path: str
    check: str
    message: str


@dataclasses.dataclass
class VerificationReport:
    """Findings for a set of garments; empty findings = all good."""

    checked: tuple
    findings: list = dataclasses.field(default_factory=list)

    @property
    def ok(self):
        return not self.findings

    def for_garment(self, path):
        """Messages about the garment at ``path``."""
        return [f.message for f in self.findings if f.path == path]


def _skinning_queries(stage, paths):
    """Garment path -> (skeleton path, SkinningQuery, SkeletonQuery), as consumers find them."""
    roots = {}
    for path in paths:
        root = UsdSkel.Root.Find(stage.GetPrimAtPath(path))
        if root:
            roots[str(root.GetPrim().GetPath())] = root
    wanted, found = set(paths), {}
    predicate = Usd.TraverseInstanceProxies()
    for root in roots.values():
        cache = UsdSkel.Cache()
        cache.Populate(root, predicate)
        for binding in cache.ComputeSkelBindings(root, predicate):
            skel = binding.GetSkeleton()
            for query in binding.GetSkinningTargets():
                path = str(query.GetPrim().GetPath())
                if path in wanted:
                    found[path] = (str(skel.GetPrim().GetPath()), query, cache.GetSkelQuery(skel))
    return found


def _influence_findings(path, query, skel_query, n_points):
    """Influence checks: presence, sizes, index range, joint names, row sums."""
    problems = []
    influences = query.ComputeVaryingJointInfluences(n_points) if query.HasJointInfluences() else None
    if influences is None:
        return ["no usable joint influences (interpolation, elementSize or sizes)"]
    k = query.GetNumInfluencesPerComponent()
    skel_joints = list(skel_query.GetJointOrder())
    order = query.GetJointOrder()
    n_joints = len(order) if order else len(skel_joints)
    if order and not set(order) <= set(skel_joints):
        problems.append("skel:joints names joints the skeleton does not have")
    ok, why = UsdSkel.BindingAPI.ValidateJointIndices(influences[0], n_joints)
    if not ok:
        problems.append(f"joint indices invalid: {why}")
    sums = np.asarray(influences[1], np.float64).reshape(n_points, k).sum(axis=1)
    bad = np.flatnonzero(np.abs(sums - 1.0) > TOLERANCES.weight_sum)
    if bad.size:
        problems.append(f"{bad.size} points have weights not summing to 1 (first: point {bad[0]})")
    return problems


def _bind_pose_finding(prim, query, skel_query):
    """Skin at bind pose with UsdSkel and compare against the garment's world points."""
    time, points = bind_points(prim)
    if points is None or len(points) == 0:
        return "has no points"
    identity = Vt.Matrix4dArray([Gf.Matrix4d(1)] * len(skel_query.GetJointOrder()))
    skinned = Vt.Vec3fArray(points)
    if not query.ComputeSkinnedPoints(identity, skinned, time):
        return "UsdSkel could not skin it (ComputeSkinnedPoints failed)"
    xf_cache = UsdGeom.XformCache(placement_time(prim))
    skel_to_world = xf_cache.GetLocalToWorldTransform(skel_query.GetSkeleton().GetPrim())
    got = transform_points(skinned, skel_to_world)
    want = transform_points(points, xf_cache.GetLocalToWorldTransform(prim))
    diagonal = float(np.linalg.norm(want.max(axis=0) - want.min(axis=0))) or 1.0
    error = float(np.abs(got - want).max())
    allowed = TOLERANCES.bind_pose * diagonal + 1e-6 + _rounding(skinned, skel_to_world)
    if error > allowed:
        return f"bind-pose skinning moves points by up to {error:.3g} (check geomBindTransform)"
    return None


def _rounding(skinned, skel_to_world):
    """How far single-precision skinning can round a point, in world units.

    UsdSkel skins ``float`` points, so a point far from the skeleton's origin comes
    back a few of its own ulps off; a wrong geomBindTransform moves it by far more.
    """
    largest = float(np.abs(np.asarray(skinned, np.float64)).max())
    linear = np.array(skel_to_world, np.float64)[:3, :3]
    return TOLERANCES.skinning_rounding * largest * float(np.linalg.norm(linear, 2))


def load_validators():
    """Import ``pxr.UsdValidation`` and load the validators garments are checked with.

    Done lazily otherwise; a long-lived process (a batch worker) does it once up
    front, so no stage pays for it or is stopped in the middle of it.
    """
    from pxr import UsdValidation

    UsdValidation.ValidationContext(keywords=list(VALIDATION_KEYWORDS))


def _validation_findings(stage, paths):
    """UsdValidation errors whose sites are garment prims."""
    from pxr import UsdValidation

    wanted = set(paths)
    context = UsdValidation.ValidationContext(keywords=list(VALIDATION_KEYWORDS))
    findings = []
    for error in context.Validate(stage):
        if error.GetType() != UsdValidation.ValidationErrorType.Error:
            continue
        for site in error.GetSites():
            path = str(site.GetPrim().GetPath()) if site.IsPrim() else None
            if path in wanted:
                findings.append(Finding(path, f"validation:{error.GetIdentifier()}",
                                        prim_message(path, error.GetMessage())))
    return findings


def verify_garments(stage, expected):
    """Verify the composed bindings of garments.

    Parameters
    ----------
    stage : Usd.Stage
    expected : dict
        Garment path -> skeleton path it must be bound to.

    Returns
    -------
    VerificationReport
    """
    report = VerificationReport(checked=tuple(expected))
    found = _skinning_queries(stage, list(expected))
    for path, skeleton in expected.items():
        report.findings.extend(_garment_findings(stage, path, skeleton, found.get(path)))
    report.findings.extend(_validation_findings(stage, list(expected)))
    for finding in report.findings:
        log.debug("verification: %s", finding.message)
    return report


def _garment_findings(stage, path, skeleton, entry):
    if entry is None:
        return [Finding(path, "cache", prim_message(path, "not found by UsdSkel.Cache as a skinned prim"))]
    bound_to, query, skel_query = entry
    if bound_to != skeleton:
        return [Finding(path, "cache", prim_message(path, f"bound to <{bound_to}>, expected <{skeleton}>"))]
    prim = stage.GetPrimAtPath(path)
    n_points = len(bind_points(prim)[1] or [])
    problems = [("influences", p) for p in _influence_findings(path, query, skel_query, n_points)]
    if not problems:
        pose = _bind_pose_finding(prim, query, skel_query)
        problems += [("bind-pose", pose)] if pose else []
    return [Finding(path, check, prim_message(path, what)) for check, what in problems]
