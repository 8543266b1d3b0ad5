"""``transfer_stage``: bind every garment of a stage, all or nothing.

Order of work, so a failure anywhere leaves every file as it was:

1. open the stage (or an in-memory overlay sublayering it) and discover;
2. compute every garment's weights (one ``BodySurface`` per body set, reused);
3. author every binding in memory, check shadowing, verify the composed result;
4. check every dirtied layer can be saved, export each to a sibling temp file,
   then ``os.replace`` them all. On any failure the temps are removed and the
   in-memory edits are discarded.
"""

import logging
import os

from pxr import Usd

from .. import __version__
from . import authoring, discovery, saving, verification
from ..errors import AuthoringError, SkinTransferError
from .jobs import compute_jobs
from ..quality.report import StageReport
from ..settings import DEFAULT_SETTINGS

log = logging.getLogger(__name__)

ON_EXISTING = ("skip", "overwrite", "error")


def transfer_stage(stage, output=None, *, settings=None, garments=None, bodies=None,
                   on_existing="skip", dry_run=False, report=None, report_dir=None,
                   quality=False, truth=None, cli_overrides=None):
    """Bind every garment of ``stage`` to its body's skeleton.

    Parameters
    ----------
    stage : str or os.PathLike
        Stage file to read.
    output : str or os.PathLike, optional
        Overlay file to write (sublayers ``stage``); default: edit each
        garment's own layer in place.
    settings : TransferSettings, optional
        Base settings (below CLI overrides and schema values).
    garments, bodies : iterable of str, optional
        Prim paths narrowing discovery.
    on_existing : {"skip", "overwrite", "error"}
        What to do with garments that already have a binding.
    dry_run : bool
        Compute and report only; write nothing.
    report : str or os.PathLike, optional
        JSON report file.
    report_dir : str or os.PathLike, optional
        Directory for ``report.json`` (and pictures when available).
    quality : bool
        Fill ``GarmentReport.quality`` through :func:`.jobs.quality_hook`.
    truth : str or os.PathLike, optional
        ``.npz`` of reference weights (``joints`` + one array per prim path); adds the
        error against them to the quality figures (implies ``quality``).
    cli_overrides : dict, optional
        Setting name -> value given on the command line.

    Returns
    -------
    StageReport

    Raises
    ------
    SkinTransferError
        Any failure; ``exc.report`` holds the StageReport when one was built.
    """
    if on_existing not in ON_EXISTING:
        raise ValueError(f"on_existing must be one of {ON_EXISTING}")
    stage_path = os.fspath(stage)
    output = os.fspath(output) if output is not None else None
    result = StageReport(stage_path, output, "overlay" if output else "in-place", dry_run,
                         version=__version__)
    if output:
        saving.check_output(stage_path, output)
    usd_stage, overlay = _open(stage_path, output)
    options = {"base": settings or DEFAULT_SETTINGS, "overrides": dict(cli_overrides or {}),
               "on_existing": on_existing, "quality": quality, "report_dir": report_dir,
               "truth": truth}
    try:
        plans = discovery.discover(usd_stage, garments=garments, bodies=bodies)
        jobs = compute_jobs(usd_stage, plans, result, options)
        if not dry_run:
            result.written = _write(usd_stage, jobs, overlay, output)
    except SkinTransferError as exc:
        _mark_unwritten(result, exc)
        exc.report = result
        _write_reports(result, report, report_dir)
        raise
    _write_reports(result, report, report_dir)
    return result


def _mark_unwritten(result, exc):
    """After a failure nothing is saved: no garment may still read ``bound``."""
    for garment in result.garments:
        if garment.status == "bound":
            garment.status, garment.reason = "failed", f"not written: {exc}"


def _open(stage_path, output):
    """(stage, overlay layer or None)."""
    layer = saving.open_layer(stage_path)
    if not output:
        return Usd.Stage.Open(layer, Usd.Stage.LoadAll), None
    overlay = authoring.create_overlay(stage_path, output)
    return Usd.Stage.Open(overlay, Usd.Stage.LoadAll), overlay


# --------------------------------------------------------------------------- write


def _write(stage, jobs, overlay, output):
    """Author, check, verify and save; returns the files replaced."""
    before = _dirty_layers(stage)
    try:
        layers_by_garment = _author_all(stage, jobs, overlay, output)
        _verify(stage, jobs)
        if overlay is not None:
            return saving.save_overlay(overlay, output)
        dirty = [layer for layer in _dirty_layers(stage) if layer not in before]
        return saving.save_layers(dirty, _owners(dirty, layers_by_garment))
    except BaseException:
        if overlay is None:
            saving.discard_edits([x for x in _dirty_layers(stage) if x not in before])
        raise


def _author_all(stage, jobs, overlay, output):
    target = Usd.EditTarget(overlay) if overlay is not None else None
    authored = [authoring.author_binding(stage, job.binding, target) for job in jobs]
    problems = []
    for job, done in zip(jobs, authored):
        # The overlay is built in a scratch layer; report the file it becomes.
        job.report.layer = str(output) if overlay is not None else done.layer
        problems += authoring.shadowing_problems(stage, done, job.binding.skeleton)
    if problems:
        hint = "" if overlay is not None else "; write an overlay with -o instead"
        raise AuthoringError(problems[0] + hint)
    return {done.path: done.layers for done in authored}


def _verify(stage, jobs):
    checked = verification.verify_garments(stage, {j.binding.path: j.binding.skeleton for j in jobs})
    for job in jobs:
        job.report.verification = checked.for_garment(job.binding.path)
    if not checked.ok:
        raise AuthoringError(checked.findings[0].message)


def _owners(layers, layers_by_garment):
    """Layer identifier -> first garment that dirtied it (for error messages)."""
    owners = {}
    for path, identifiers in layers_by_garment.items():
        for identifier in identifiers:
            owners.setdefault(identifier, path)
    return {layer.identifier: owners.get(layer.identifier, "/") for layer in layers}


def _write_reports(result, report, report_dir):
    if report:
        result.write_json(report)
    if report_dir:
        os.makedirs(report_dir, exist_ok=True)
        result.write_json(os.path.join(os.fspath(report_dir), "report.json"))


# --------------------------------------------------------------------------- layers

def _dirty_layers(stage):
    session = stage.GetSessionLayer()
    return [layer for layer in stage.GetUsedLayers() if layer.dirty and layer != session]
