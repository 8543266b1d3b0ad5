"""Per-garment work done before anything is written: settings, weights, report.

:func:`compute_jobs` turns discovery's plans into :class:`Job` objects (the
binding to author plus its report) and leaves the stage untouched, so the
pipeline can refuse to write anything when one garment fails.

A garment we bound before whose :mod:`.provenance` digest still matches its
inputs is up to date and is not recomputed; one whose digest differs is stale
and is recomputed (``force`` recomputes them all). A garment bound by another
tool, with no provenance of ours, is skipped unless ``on_existing`` says
otherwise. With ``plan_only`` the same decisions are made and nothing is
computed: the garments that would be are reported ``pending``.
"""

import dataclasses
import logging
import os
import time

from ..core.surface_cache import SURFACES, surface_key
from ..errors import AuthoringError, SkinTransferError, prim_message
from ..quality.report import GarmentReport
from . import authoring, bind_pose, meshdata, placement_checks, provenance, schema, variants
from .garment_logging import naming_garment
from .report_figures import earlier_picture, picture_hook, quality_hook

log = logging.getLogger(__name__)


@dataclasses.dataclass
class Job:
    """One garment that will be authored."""

    binding: authoring.GarmentBinding
    report: GarmentReport


@dataclasses.dataclass
class _Inputs:
    """What one garment's weights are computed from, read but not yet computed."""

    prim: object
    settings: object
    sources: dict
    source: "_Source"
    arrays: meshdata.GarmentArrays
    mask: object
    digest: str
    freshness: str


@dataclasses.dataclass
class _Source:
    """One source body set: its arrays, digest, and (built on first need) its surface."""

    body: meshdata.BodyArrays
    key: str
    digest: str
    surface: object = None


def compute_jobs(stage, plans, result, options):
    """Weights for every garment; raises the first failure after reporting all of them.

    Parameters
    ----------
    stage : Usd.Stage
    plans : list of discovery.CharacterPlan
    result : StageReport
        Receives one GarmentReport per garment, in plan order.
    options : dict
        ``base`` (TransferSettings), ``overrides`` (dict), ``on_existing``,
        ``quality`` (bool), ``report_dir`` (path or None), ``truth`` (path of
        reference weights or None), ``force`` (recompute up-to-date garments),
        ``plan_only`` (compute nothing: report ``pending`` garments); optionally
        ``surfaces``, a dict that keeps body surfaces for later calls (the same
        body under another variant selection is not rebuilt).

    Returns
    -------
    list of Job
        The garments to author (skipped, excluded and up-to-date ones are only
        reported; none with ``plan_only``).

    Raises
    ------
    SkinTransferError
        The first garment failure.
    """
    jobs, failures = [], []
    total = sum(len(plan.garments) for plan in plans)
    for plan in plans:
        skeleton = bind_pose.read_skeleton(stage, plan.skeleton)
        if options.get("truth"):
            from ..quality import evaluation  # only --truth pays for the metrics' imports

            options = dict(options, truth_weights=evaluation.load_truth(options["truth"], skeleton.joints))
        surfaces = options.get("surfaces", {})
        if options["quality"] or options["report_dir"] or options.get("truth"):
            _warn_missing_roles(skeleton, options.setdefault("warned", set()))
        for garment in plan.garments:
            log.info("%s", garment.path, extra={"progress": (len(result.garments) + 1, total)})
            selection = [c.to_dict() for c in variants.variant_chain(stage.GetPrimAtPath(garment.path))]
            try:
                job = _garment(stage, plan, garment, skeleton, surfaces, options, selection)
            except SkinTransferError as exc:
                failures.append(exc)
                reason = str(exc).removeprefix(f"<{garment.path}>: ")
                result.garments.append(GarmentReport(garment.path, "failed", reason=reason,
                                                     skeleton=plan.skeleton, variants=selection))
                continue
            result.garments.append(job.report if isinstance(job, Job) else job)
            result.garments[-1].variants = selection
            if isinstance(job, Job):
                job.report.status = "dry-run" if result.dry_run else "bound"
                jobs.append(job)
    if failures:
        if options.get("plan_only"):
            for report in result.garments:
                if report.status == "pending":
                    report.status, report.reason = "failed", f"not written: {failures[0]}"
        raise failures[0]
    return jobs


def _left_alone(prim, plan, garment, on_existing):
    """A GarmentReport for an excluded or skipped garment, else what to compare it with.

    Returns ``"new"`` (not bound), ``"ours"`` (bound by us: compare digests) or
    ``"overwrite"`` (bound by another tool, replaced on request) instead.
    """
    excluded, source = schema.is_excluded(prim)
    if excluded:
        return GarmentReport(garment.path, "excluded", skeleton=plan.skeleton,
                             reason=f"skinTransfer:exclude ({source})")
    problem = authoring.instance_problem(prim)
    if problem:
        raise AuthoringError(prim_message(garment.path, (
            f"{problem}; make that prim non-instanceable, bind the instanced asset itself, "
            "or exclude it (skinTransfer:exclude)")))
    if not garment.already_bound:
        return "new"
    if on_existing == "error":
        raise AuthoringError(prim_message(garment.path, "is already bound "
                                          "(use --on-existing overwrite or skip)"))
    if provenance.recorded(prim) is not None:
        return "ours"
    if on_existing == "overwrite":
        return "overwrite"
    return GarmentReport(garment.path, "skipped", skeleton=plan.skeleton, freshness="foreign",
                         reason="already bound by another tool (no usd_skin_transfer provenance)")


def _inputs(stage, plan, garment, skeleton, surfaces, options, selection):
    """The garment's ``_Inputs``, or a GarmentReport for a garment left alone or up to date."""
    prim = stage.GetPrimAtPath(garment.path)
    found = _left_alone(prim, plan, garment, options["on_existing"])
    if isinstance(found, GarmentReport):
        return found
    if not meshdata.has_points(prim):
        # UsdSkel skins an empty mesh as it is; failing the character for it would stop a build.
        log.warning("%s", prim_message(garment.path, "has no points: nothing to bind, left as it is"))
        return GarmentReport(garment.path, "skipped", skeleton=plan.skeleton, points=0,
                             reason="has no points: nothing to bind")
    settings, setting_sources = schema.resolve_settings(prim, options["base"], options["overrides"])
    source = _source(stage, plan, prim, skeleton, surfaces)
    arrays = meshdata.read_garment(stage, garment.path, skeleton)
    mask = schema.inpaint_mask(prim, len(arrays.points))
    digest = provenance.garment_digest(source.digest, arrays, settings, mask, skeleton=plan.skeleton)
    freshness = found
    if found == "ours":
        force = options.get("force") or options["on_existing"] == "overwrite"
        if provenance.recorded_digest(prim) == digest and not force:
            return GarmentReport(garment.path, "skipped", skeleton=plan.skeleton, digest=digest,
                                 freshness="up-to-date", settings=dataclasses.asdict(settings),
                                 sources=dict(setting_sources), points=len(arrays.points),
                                 picture=earlier_picture(options.get("report_dir"), garment.path,
                                                          selection),
                                 reason="already bound and up to date (its usd_skin_transfer "
                                        "digest matches its inputs)")
        freshness = "forced" if provenance.recorded_digest(prim) == digest else "stale"
    return _Inputs(prim, settings, setting_sources, source, arrays, mask, digest, freshness)


#: Why a garment is recomputed, by freshness (the report's ``reason``).
_RECOMPUTED = {"stale": "was stale (its inputs changed since it was bound): recomputed",
               "forced": "up to date, recomputed on request (--force or --on-existing overwrite)",
               "overwrite": "was bound by another tool: overwritten"}


def _garment(stage, plan, garment, skeleton, surfaces, options, selection):
    """A Job, or a GarmentReport for a garment left alone (``selection``: its variants)."""
    found = _inputs(stage, plan, garment, skeleton, surfaces, options, selection)
    if isinstance(found, GarmentReport):
        return found
    if options.get("plan_only"):
        return GarmentReport(garment.path, "pending", skeleton=plan.skeleton, digest=found.digest,
                             freshness=found.freshness, points=len(found.arrays.points))
    settings, arrays, mask = found.settings, found.arrays, found.mask
    body, surface = found.source.body, _surface(found.source)
    _warn(garment.path, placement_checks.units_mismatch(found.prim, [stage.GetPrimAtPath(p) for p in body.paths]))
    start = time.perf_counter()
    transfer = _transfer(garment.path, arrays, surface, settings, mask)
    _warn(garment.path, placement_checks.far_from_body(transfer))
    report = GarmentReport.from_transfer(garment.path, plan.skeleton, transfer, settings, found.sources,
                                         time.perf_counter() - start)
    report.digest, report.freshness = found.digest, found.freshness
    report.reason = _RECOMPUTED.get(found.freshness, "")
    if options["quality"] or options.get("truth"):
        truth = options.get("truth_weights", {}).get(garment.path)
        report.quality = quality_hook(skeleton=skeleton, body=body, garment=arrays,
                                      result=transfer, settings=settings, truth=truth)
    if options["report_dir"]:
        picture = picture_hook(options["report_dir"], skeleton=skeleton, body=body, garment=arrays,
                               result=transfer, selection=selection)
        report.picture = os.path.basename(picture) if picture else None
    indices, weights = transfer.sparse_influences()
    custom = provenance.provenance(settings, found.digest)
    binding = authoring.GarmentBinding(garment.path, plan.skeleton, tuple(skeleton.joints), indices,
                                       weights, arrays.geom_bind, body.skinning_method, custom)
    return Job(binding, report)


def _warn(path, why):
    """Log why a garment that binds validly is probably not where it belongs (None: it is)."""
    if why:
        log.warning("%s", prim_message(path, why))


def _transfer(path, arrays, surface, settings, mask):
    """``transfer_weights`` on one garment; its errors and the core's warnings name the prim."""
    # Imported here: deciding what is up to date needs no solver.
    from ..core.transfer import transfer_weights

    try:
        with naming_garment(path):
            return transfer_weights(None, None, None, arrays.points, arrays.triangles, settings,
                                    body=surface, inpaint_mask=mask)
    except SkinTransferError as exc:
        text = str(exc)
        raise type(exc)(text if text.startswith("<") else prim_message(path, text)) from exc


def _source(stage, plan, prim, skeleton, surfaces):
    """The ``_Source`` of the garment's source bodies, read once per body set.

    The key holds the variants defining each body, so a body that a variant
    selection changes is read again under it.
    """
    sources = schema.source_bodies(prim)
    paths = tuple(sources) if sources else plan.bodies
    key = (plan.skeleton, paths, tuple(variants.variant_chain(stage.GetPrimAtPath(p)) for p in paths))
    if key not in surfaces:
        body = meshdata.read_body(stage, dataclasses.replace(plan, bodies=paths), skeleton)
        content = surface_key(body.points, body.triangles, body.weights)
        surfaces[key] = _Source(body, content, provenance.body_digest(skeleton, body, content))
    return surfaces[key]


def _surface(source):
    """The source's ``BodySurface``: from the process-wide cache when it is on, else built once."""
    if source.surface is None:
        body = source.body
        source.surface = SURFACES.surface(body.points, body.triangles, body.weights, key=source.key)
    return source.surface


def _warn_missing_roles(skeleton, warned):
    """Say once per skeleton which roles its joint names lack, so no figure is silently missing."""
    from ..quality.poses import missing_roles_message

    message = missing_roles_message(skeleton.joints, skeleton.parents)
    if message and skeleton.path not in warned:
        warned.add(skeleton.path)
        log.warning("%s", prim_message(skeleton.path, message))
