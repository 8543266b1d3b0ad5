"""``transfer_stage``: bind every garment of a stage, all or nothing.

Order of work, so a failure anywhere leaves every file as it was:

1. open the stage (or an in-memory overlay sublayering it) and discover;
2. compute every garment's weights (one ``BodySurface`` per body set, reused);
3. author every binding in memory, check shadowing, verify the composed result;
4. check every dirtied layer can be saved, export each to a sibling temp file,
   then ``os.replace`` them all. On any failure the temps are removed and the
   in-memory edits are discarded.
"""

import dataclasses
import logging
import filecmp
import os
import stat
import tempfile
import time

from pxr import Ar, Sdf, Tf, Usd

from . import __version__, authoring, discovery, meshdata, verification
from .errors import AuthoringError, InputError, SaveError, SkinTransferError, prim_message
from .matching import BodySurface
from .report import GarmentReport, StageReport
from .settings import DEFAULT_SETTINGS
from .transfer import transfer_weights

try:
    from . import schema
except ImportError:  # schema not available: every garment uses the base settings
    schema = None

log = logging.getLogger(__name__)

ON_EXISTING = ("skip", "overwrite", "error")


@dataclasses.dataclass
class _Job:
    """One garment that will be authored."""

    binding: authoring.GarmentBinding
    report: GarmentReport


def transfer_stage(stage, output=None, *, settings=None, garments=None, bodies=None,
                   on_existing="skip", dry_run=False, report=None, report_dir=None,
                   quality=False, cli_overrides=None):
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
        Fill ``GarmentReport.quality`` through :func:`quality_hook`.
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
        _check_output(stage_path, output)
    usd_stage, overlay = _open(stage_path, output)
    options = dict(base=settings or DEFAULT_SETTINGS, overrides=dict(cli_overrides or {}),
                   on_existing=on_existing, quality=quality, report_dir=report_dir)
    try:
        jobs = _compute(usd_stage, discovery.discover(usd_stage, garments=garments, bodies=bodies),
                        result, options)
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
    layer = _open_layer(stage_path)
    if not output:
        return Usd.Stage.Open(layer, Usd.Stage.LoadAll), None
    overlay = authoring.create_overlay(stage_path, output)
    return Usd.Stage.Open(overlay, Usd.Stage.LoadAll), overlay


# --------------------------------------------------------------------------- compute


def _compute(stage, plans, result, options):
    """Weights for every garment; raises the first failure after reporting all of them."""
    jobs, failures = [], []
    total = sum(len(plan.garments) for plan in plans)
    for plan in plans:
        skeleton = meshdata.read_skeleton(stage, plan.skeleton)
        surfaces = {}
        for garment in plan.garments:
            log.info("%s", garment.path, extra={"progress": (len(result.garments) + 1, total)})
            try:
                job = _garment(stage, plan, garment, skeleton, surfaces, options)
            except SkinTransferError as exc:
                failures.append(exc)
                reason = str(exc).removeprefix(f"<{garment.path}>: ")
                result.garments.append(GarmentReport(garment.path, "failed", reason=reason,
                                                     skeleton=plan.skeleton))
                continue
            result.garments.append(job.report if isinstance(job, _Job) else job)
            if isinstance(job, _Job):
                job.report.status = "dry-run" if result.dry_run else "bound"
                jobs.append(job)
    if failures:
        raise failures[0]
    return jobs


def _garment(stage, plan, garment, skeleton, surfaces, options):
    """A _Job, or a GarmentReport for a garment left alone."""
    prim = stage.GetPrimAtPath(garment.path)
    excluded, source = schema.is_excluded(prim) if schema else (False, None)
    if excluded:
        return GarmentReport(garment.path, "excluded", skeleton=plan.skeleton,
                             reason=f"skinTransfer:exclude ({source})")
    if garment.already_bound and options["on_existing"] != "overwrite":
        if options["on_existing"] == "error":
            raise AuthoringError(prim_message(garment.path, "is already bound "
                                              "(use --on-existing overwrite or skip)"))
        return GarmentReport(garment.path, "skipped", skeleton=plan.skeleton, reason="already bound")
    settings, sources = _settings(prim, options)
    body, surface = _surface(stage, plan, prim, skeleton, surfaces)
    arrays = meshdata.read_garment(stage, garment.path, skeleton)
    mask = schema.inpaint_mask(prim, len(arrays.points)) if schema else None
    start = time.perf_counter()
    try:
        transfer = transfer_weights(None, None, None, arrays.points, arrays.triangles, settings,
                                    body=surface, inpaint_mask=mask)
    except SkinTransferError as exc:
        text = str(exc)
        raise type(exc)(text if text.startswith("<") else prim_message(garment.path, text)) from exc
    indices, weights = transfer.sparse_influences()
    report = GarmentReport.from_transfer(garment.path, plan.skeleton, transfer, settings, sources,
                                         time.perf_counter() - start)
    if options["quality"]:
        report.quality = quality_hook(skeleton=skeleton, body=body, garment=arrays,
                                      result=transfer, settings=settings)
    if options["report_dir"]:
        picture_hook(options["report_dir"], skeleton=skeleton, body=body, garment=arrays,
                     result=transfer)
    custom = {"version": __version__, "settings": dataclasses.asdict(settings)}
    binding = authoring.GarmentBinding(garment.path, plan.skeleton, tuple(skeleton.joints), indices,
                                       weights, arrays.geom_bind, body.skinning_method, custom)
    return _Job(binding, report)


def _settings(prim, options):
    if schema is not None:
        return schema.resolve_settings(prim, options["base"], options["overrides"])
    overrides = {k: v for k, v in options["overrides"].items() if v is not None}
    settings = options["base"].replace(**overrides)
    fields = [f.name for f in dataclasses.fields(settings)]
    return settings, {f: "cli" if f in overrides else "default" for f in fields}


def _surface(stage, plan, prim, skeleton, surfaces):
    """(BodyArrays, BodySurface) for the garment's source bodies, built once per body set."""
    sources = schema.source_bodies(prim) if schema else None
    key = tuple(sources) if sources else plan.bodies
    if key not in surfaces:
        body_plan = dataclasses.replace(plan, bodies=key)
        body = meshdata.read_body(stage, body_plan, skeleton)
        surfaces[key] = (body, BodySurface(body.points, body.triangles, body.weights))
    return surfaces[key]


def quality_hook(*, skeleton, body, garment, result, settings):
    """Quality metrics for one garment, or None when evaluation is not available.

    The hook for ``evaluation.garment_quality(skeleton=SkeletonInfo,
    body=BodyArrays, garment=GarmentArrays, result=TransferResult,
    settings=TransferSettings) -> dict``.
    """
    try:
        from . import evaluation
    except ImportError:
        log.warning("quality requested but the evaluation module is not available")
        return None
    measure = getattr(evaluation, "garment_quality", None)
    if measure is None:
        log.warning("quality requested but evaluation.garment_quality is not implemented")
        return None
    return measure(skeleton=skeleton, body=body, garment=garment, result=result, settings=settings)


def picture_hook(report_dir, *, skeleton, body, garment, result):
    """PNG of one garment's transfer in ``report_dir``; skipped (logged) without matplotlib."""
    try:
        from . import evaluation, pictures, poses
        test_poses = poses.test_poses(skeleton.joints, skeleton.parents, skeleton.bind_transforms)
        if not test_poses:
            return None
        closest = evaluation.closest_point_weights(garment.points, body.points, body.triangles,
                                                   body.weights)
        name = garment.path.strip("/").replace("/", "_") + ".png"
        return pictures.transfer_picture(
            os.path.join(os.fspath(report_dir), name), garment.path, garment.points,
            garment.triangles, (result.matched, result.inpainted, result.fallback), closest,
            result.weights_csr, test_poses)
    except ImportError as exc:
        log.warning("no pictures in the report directory: %s", exc)
    return None


# --------------------------------------------------------------------------- write


def _write(stage, jobs, overlay, output):
    """Author, check, verify and save; returns the files replaced."""
    before = _dirty_layers(stage)
    try:
        layers_by_garment = _author_all(stage, jobs, overlay, output)
        _verify(stage, jobs)
        if overlay is not None:
            return _save_overlay(overlay, output)
        dirty = [layer for layer in _dirty_layers(stage) if layer not in before]
        return _save_layers(dirty, _owners(dirty, layers_by_garment))
    except BaseException:
        if overlay is None:
            _discard_edits([x for x in _dirty_layers(stage) if x not in before])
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


# --------------------------------------------------------------------------- files


def _open_layer(path):
    """The stage's root layer, or InputError for a missing or non-USD file."""
    if not os.path.isfile(path):
        raise InputError(f"{path}: no such file")
    try:
        layer = Sdf.Layer.FindOrOpen(path)
    except Tf.ErrorException as exc:
        log.debug("cannot open %s: %s", path, exc)
        raise InputError(f"{path}: not a USD file, or it cannot be parsed") from None
    if layer is None:
        raise InputError(f"{path}: not a readable USD file")
    return layer


def _first_line(exc):
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[-1] if lines else type(exc).__name__


def _dir_problem(directory):
    """Why files cannot be created in ``directory``, or None."""
    if not os.path.isdir(directory):
        return "directory does not exist"
    if os.statvfs(directory).f_flag & os.ST_RDONLY:
        return "read-only filesystem"
    # Root passes os.access whatever the mode, so read the bits too.
    if not os.access(directory, os.W_OK) or not os.stat(directory).st_mode & 0o222:
        return "directory is not writable"
    return None


def _file_problem(path):
    """Why an existing file ``path`` must not be replaced, or None."""
    problem = _dir_problem(os.path.dirname(os.path.abspath(path)))
    if problem is None and os.path.exists(path) and not os.stat(path).st_mode & 0o222:
        problem = "read-only file"
    return problem


def _check_output(stage_path, output):
    ext = os.path.splitext(output)[1].lower()
    if ext not in (".usda", ".usdc", ".usd"):
        raise SaveError(f"{output}: output must be .usda, .usdc or .usd")
    if os.path.exists(output) and os.path.samefile(stage_path, output):
        raise SaveError(f"{output}: is the input stage; choose another output")
    problem = _file_problem(output)
    if problem:
        raise SaveError(f"{output}: cannot write ({problem})")


def _layer_problem(layer):
    """Why ``layer`` cannot be saved in place, or None."""
    if layer.anonymous or not layer.realPath:
        return "in-memory layer"
    if Ar.IsPackageRelativePath(layer.identifier) or layer.realPath.lower().endswith(".usdz"):
        return "inside a .usdz package"
    if not layer.permissionToSave:
        return "permission to save is off"
    return _file_problem(layer.realPath)


def _dirty_layers(stage):
    session = stage.GetSessionLayer()
    return [layer for layer in stage.GetUsedLayers() if layer.dirty and layer != session]


def _export_args(path):
    """Keep a ``.usd`` file in its current encoding (Export would pick crate)."""
    if os.path.splitext(path)[1].lower() != ".usd" or not os.path.exists(path):
        return {}
    return {"format": "usdc" if Sdf.FileFormat.FindById("usdc").CanRead(path) else "usda"}


def _file_mode(path):
    if os.path.exists(path):
        return stat.S_IMODE(os.stat(path).st_mode)
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _export_temp(layer, path):
    """Export ``layer`` to a hidden sibling of ``path``; returns the temp path."""
    directory, name = os.path.split(os.path.abspath(path))
    stem, ext = os.path.splitext(name)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{stem}.", suffix=ext, dir=directory)
        os.close(fd)
    except OSError as exc:
        raise SaveError(f"{path}: cannot write next to it ({exc.strerror})") from None
    try:
        if not layer.Export(tmp, args=_export_args(path)):
            raise SaveError(f"{path}: export failed")
        os.chmod(tmp, _file_mode(path))
    except (OSError, Tf.ErrorException) as exc:
        _remove([tmp])
        raise SaveError(f"{path}: cannot be written ({_first_line(exc)})") from None
    except BaseException:
        _remove([tmp])
        raise
    return tmp


def _remove(paths):
    for path in paths:
        if os.path.exists(path):
            os.remove(path)


def _save_layers(layers, owners):
    """Check, export to temps, then replace every layer; returns the files written."""
    for layer in layers:
        problem = _layer_problem(layer)
        if problem:
            raise SaveError(prim_message(owners[layer.identifier], f"cannot save layer "
                                         f"{layer.identifier}: {problem}; nothing was written"))
    temps = []
    try:
        for layer in layers:
            temps.append(_export_temp(layer, layer.realPath))
        for tmp, layer in zip(temps, layers):
            os.replace(tmp, layer.realPath)
    except OSError as exc:
        raise SaveError(f"{exc.filename}: cannot be replaced ({exc.strerror})") from None
    finally:
        _remove(temps)
    for layer in layers:
        layer.Reload(force=True)
    return sorted(layer.realPath for layer in layers)


def _save_overlay(overlay, output):
    """Write the overlay to ``output``; an identical existing file is left alone."""
    tmp = _export_temp(overlay, output)
    try:
        if os.path.exists(output) and filecmp.cmp(tmp, output, shallow=False):
            log.debug("%s unchanged", output)
            return []
        os.replace(tmp, output)
    finally:
        _remove([tmp])
    return [os.path.abspath(output)]


def _discard_edits(layers):
    """Drop in-memory edits so later opens in this process see the files."""
    for layer in layers:
        try:
            layer.Reload(force=True)
        except Tf.ErrorException:
            log.debug("could not reload %s", layer.identifier)
