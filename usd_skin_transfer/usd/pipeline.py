"""``transfer_stage``: bind every garment of a stage, all or nothing.

Order of work, so a failure anywhere leaves every file as it was:

1. open the stage (or an in-memory overlay sublayering it) and find every
   combination of the variant sets that hold garments (:mod:`.combinations`);
2. under each, discover and compute every garment not met before (one
   ``BodySurface`` per body, reused; :mod:`.runs`);
3. under each, author its garments' bindings in memory (inside the variants that
   define them) and check shadowing; then, under each again, verify every garment
   it composes;
4. check every dirtied layer can be saved, export each to a sibling temp file,
   then ``os.replace`` them all. On any failure the temps are removed and the
   in-memory edits are discarded.

Combinations are composed in the stage's session layer, which is never saved.

Garments we bound before are recomputed only when their inputs changed (see
:mod:`.provenance`); with ``-o`` the previous overlay is carried over first
(:mod:`.resume`). :func:`pending` tells, without computing, what would be.
"""

import logging
import os

import numpy as np
from pxr import Sdf, Usd

from .. import __version__
from ..errors import AuthoringError, SkinTransferError, prim_message
from ..quality.report import StageReport
from ..settings import DEFAULT_SETTINGS
from . import authoring, resume, save_checks, saving, verification
from .combinations import MAX_COMBINATIONS, combinations
from .composition import check_composed
from .edit_targets import defining_edit_target
from .overlay import create_overlay
from .runs import compute_runs, labelled
from .variants import Choice, apply_selection, in_place_target, overlay_target

log = logging.getLogger(__name__)

ON_EXISTING = ("skip", "overwrite", "error")


def transfer_stage(stage, output=None, *, settings=None, garments=None, bodies=None,
                   on_existing="skip", dry_run=False, report=None, report_dir=None,
                   quality=False, truth=None, cli_overrides=None, variants="all",
                   max_combinations=MAX_COMBINATIONS, force=False):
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
        Fill ``GarmentReport.quality`` through :func:`.report_figures.quality_hook`.
    truth : str or os.PathLike, optional
        ``.npz`` of reference weights (``joints`` + one array per prim path); adds the
        error against them to the quality figures (implies ``quality``).
    cli_overrides : dict, optional
        Setting name -> value given on the command line.
    variants : {"all", "selected"}
        ``all``: bind the garments of every combination of the variant sets that
        hold garments, each inside the variants defining it; ``selected``: only
        under the stage's own selection (still authored inside its variants).
    max_combinations : int
        More combinations than this is an error (nothing is computed).
    force : bool
        Recompute garments we bound even when their digest says they are up to date.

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
        save_checks.check_output(stage_path, output)
    if report:
        save_checks.check_report_path(os.fspath(report))
    if report_dir:
        save_checks.check_report_path(os.fspath(report_dir), directory=True)
    usd_stage, overlay, carried = _open(stage_path, output)
    options = {"base": settings or DEFAULT_SETTINGS, "overrides": dict(cli_overrides or {}),
               "on_existing": on_existing, "quality": quality, "report_dir": report_dir,
               "truth": truth, "force": force}
    try:
        selections = combinations(usd_stage, variants, max_combinations)
        result.selections = [[Choice(p, s, v).to_dict() for (p, s), v in sel.items()]
                             for sel in selections]
        runs = compute_runs(usd_stage, selections, result, options, garments=garments, bodies=bodies)
        unchanged = overlay is not None and carried and carried.metadata_same
        if not dry_run and not (unchanged and not any(run.jobs for run in runs)):
            result.written = _write(usd_stage, runs, overlay, output)
    except SkinTransferError as exc:
        _mark_unwritten(result, exc)
        exc.report = result
        _write_reports(result, report, report_dir)
        raise
    finally:
        apply_selection(usd_stage, {})
    _write_reports(result, report, report_dir)
    return result


def _mark_unwritten(result, exc):
    """After a failure nothing is saved: no garment may still read ``bound``."""
    for garment in result.garments:
        if garment.status == "bound":
            garment.status, garment.reason = "failed", f"not written: {exc}"


def pending(stage, output=None, *, settings=None, garments=None, bodies=None, on_existing="skip",
            cli_overrides=None, variants="all", max_combinations=MAX_COMBINATIONS, force=False,
            report_dir=None):
    """What :func:`transfer_stage` with these arguments would compute or write, computing nothing.

    ``report_dir``: where an earlier run drew pictures (up-to-date garments keep theirs).

    Returns
    -------
    report : StageReport
        Garments left alone or up to date as :func:`transfer_stage` reports them;
        those it would compute have status ``pending``.
    work : list of (str, str)
        (garment path, why: ``new``, ``stale``, ``forced``, ``overwrite``), plus
        ``(output, "overlay")`` when the overlay file would be (re)written;
        empty when the stage is up to date.

    Raises
    ------
    SkinTransferError
        What :func:`transfer_stage` would raise before computing; ``exc.report``
        holds the report.
    """
    stage_path = os.fspath(stage)
    output = os.fspath(output) if output is not None else None
    result = StageReport(stage_path, output, "overlay" if output else "in-place", version=__version__)
    options = {"base": settings or DEFAULT_SETTINGS, "overrides": dict(cli_overrides or {}),
               "on_existing": on_existing, "quality": False, "report_dir": report_dir, "truth": None,
               "force": force, "plan_only": True}
    usd_stage = None
    try:
        if output:
            save_checks.check_output(stage_path, output)
        usd_stage, overlay, carried = _open(stage_path, output)
        selections = combinations(usd_stage, variants, max_combinations)
        compute_runs(usd_stage, selections, result, options, garments=garments, bodies=bodies)
    except SkinTransferError as exc:
        exc.report = result
        raise
    finally:
        if usd_stage is not None:
            apply_selection(usd_stage, {})
    work = [(g.path, g.freshness) for g in result.garments if g.status == "pending"]
    if overlay is not None and not (carried and carried.metadata_same):
        work.append((output, "overlay"))
    return result, work


def _open(stage_path, output):
    """(stage, overlay layer or None, what the overlay carried over from its file or None)."""
    layer = saving.open_layer(stage_path)
    if not output:
        stage = Usd.Stage.Open(layer, Usd.Stage.LoadAll)
        check_composed(stage)
        return stage, None, None
    overlay = create_overlay(stage_path, output)
    carried = resume.carry_over(overlay, output)
    stage = Usd.Stage.Open(overlay, Usd.Stage.LoadAll)
    check_composed(stage)
    save_checks.check_output_apart(output, stage.GetUsedLayers())
    return stage, overlay, carried


# --------------------------------------------------------------------------- write


def _write(stage, runs, overlay, output):
    """Author, check and verify under every combination, then save; returns the files replaced."""
    before = _dirty_layers(stage, runs)
    try:
        layers_by_garment, sites = {}, {}
        for run in runs:
            apply_selection(stage, run.selection)
            layers_by_garment.update(_author_all(stage, run, overlay, output, sites))
        jobs = [job for run in runs for job in run.jobs]
        for run in runs:
            apply_selection(stage, run.selection)
            _verify(stage, run, jobs)
        apply_selection(stage, {})
        if overlay is not None:  # a variant may compose a layer the first look did not see
            save_checks.check_output_apart(output, [layer for run in runs for layer in run.layers])
            return saving.save_overlay(overlay, output)
        dirty = [layer for layer in _dirty_layers(stage, runs) if layer not in before]
        return saving.save_layers(dirty, _owners(dirty, layers_by_garment))
    except BaseException:
        if overlay is None:
            saving.discard_edits([x for x in _dirty_layers(stage, runs) if x not in before])
        raise


def _author_all(stage, run, overlay, output, sites):
    """Author ``run``'s jobs while it is composed: in the overlay inside their variants, or in place.

    ``sites`` maps (layer, spec path) -> (binding, selection) across runs: one asset
    spec that two uses would need to bind differently is refused.
    """
    authored = []
    for job in run.jobs:
        path = job.binding.path
        prim = stage.GetPrimAtPath(path)
        if overlay is not None:
            target = overlay_target(overlay, path, run.chains[path])
        else:
            target = in_place_target(prim) or defining_edit_target(prim)
        _claim_site(sites, target, job.binding, run)
        authored.append(authoring.author_binding(stage, job.binding, target))
    problems = []
    for job, done in zip(run.jobs, authored):
        # The overlay is built in a scratch layer; report the file it becomes.
        job.report.layer = str(output) if overlay is not None else done.layer
        problems += authoring.shadowing_problems(stage, done, job.binding.skeleton)
    if problems:
        hint = "" if overlay is not None else "; write an overlay with -o instead"
        raise labelled(AuthoringError(problems[0] + hint), run.label)
    return {done.path: done.layers for done in authored}


def _claim_site(sites, target, binding, run):
    """Refuse a spec already holding another garment use's different binding."""
    if target is None:
        return
    spec = target.MapToSpecPath(Sdf.Path(binding.path))
    key = (target.GetLayer().identifier, str(spec))
    if key not in sites:
        sites[key] = (binding, run.label)
        return
    first, label = sites[key]
    same = (first.indices.shape == binding.indices.shape and np.array_equal(first.indices, binding.indices)
            and np.allclose(first.weights, binding.weights) and np.allclose(first.geom_bind, binding.geom_bind))
    if not same:
        raise labelled(AuthoringError(prim_message(binding.path, (
            f"its binding goes to <{spec}> in {os.path.basename(key[0])}, which the garment "
            f"<{first.path}> {label + ' ' if label else ''}also uses with another placement or body; "
            "one layer cannot hold both: write an overlay with -o instead"))), run.label)


def _verify(stage, run, jobs):
    """Verify every garment ``run`` composes (its own jobs and those met before)."""
    checked = verification.verify_garments(stage, run.garments)
    for job in jobs:
        if run.garments.get(job.binding.path) and job.report.variants == _report_form(run, job):
            found = [m for m in checked.for_garment(job.binding.path) if m not in job.report.verification]
            job.report.verification += found
    if not checked.ok:
        raise labelled(AuthoringError(checked.findings[0].message), run.label)


def _report_form(run, job):
    return [c.to_dict() for c in run.chains[job.binding.path]]


def _owners(layers, layers_by_garment):
    """Layer identifier -> first garment that dirtied it (for error messages)."""
    owners = {}
    for path, identifiers in layers_by_garment.items():
        for identifier in identifiers:
            owners.setdefault(identifier, path)
    return {layer.identifier: owners.get(layer.identifier, "/") for layer in layers}


def _write_reports(result, report, report_dir):
    # Folders made where a link points (a dangling one included), as the checks found them.
    if report:
        report = save_checks.file_behind(os.fspath(report))
        os.makedirs(os.path.dirname(report), exist_ok=True)
        result.write_json(report)
    if report_dir:
        report_dir = save_checks.file_behind(os.fspath(report_dir))
        os.makedirs(report_dir, exist_ok=True)
        result.write_json(os.path.join(report_dir, "report.json"))


# --------------------------------------------------------------------------- layers

def _dirty_layers(stage, runs):
    """Dirty layers of every combination (each run holds its layers, so none is released)."""
    session = stage.GetSessionLayer()
    used = {layer.identifier: layer for run in runs for layer in run.layers}
    return [layer for layer in used.values() if layer.dirty and layer != session]
