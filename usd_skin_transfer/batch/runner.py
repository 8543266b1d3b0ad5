"""``run_batch``: every stage of a batch, each all or nothing, on Dask.

Order of work:

1. find the stages (:mod:`.stages`);
2. look at them in this process first, computing nothing (``pipeline.pending``):
   stages found up to date, or failing on their input, are reported at once,
   until the first stage with work to do (or until looking on would take longer
   than :data:`CLUSTER_START_SECONDS`), so a rerun with nothing to do never
   starts a cluster;
3. run every other stage as one task on the cluster (:mod:`.engine`), which
   looks at its digests again and computes what is stale;
4. write the JSON report and the review page.
"""

import dataclasses
import logging
import os
import time

from ..errors import SkinTransferError
from . import outcomes
from .review import write_review
from .stages import StageOptions, find_stages

log = logging.getLogger(__name__)

#: What starting the embedded cluster costs, in seconds (1.5-2.5 measured on
#: 2 cores): this process looks at stages itself while that is quicker.
CLUSTER_START_SECONDS = 3.0


def _look(spec, options, progress=None):
    """The stage's outcome when nothing has to be computed, else None.

    Its log records are kept with the outcome; a stage handed to the cluster
    logs them again there.
    """
    from ..usd.pipeline import pending

    start = time.perf_counter()
    error = None
    with outcomes.captured(logging.DEBUG if options.debug else logging.WARNING) as logs:
        try:
            report, work = pending(spec.path, spec.output, settings=options.settings,
                                   on_existing=options.on_existing, cli_overrides=options.overrides,
                                   force=options.force, report_dir=spec.report_dir,
                                   variants=options.variants,
                                   max_combinations=options.max_combinations)
        except SkinTransferError as exc:
            report, work, error = getattr(exc, "report", None), [], str(exc)
    if work:
        log.debug("%s: %d to compute (%s)", spec.given, len(work), work[0][1])
        return None
    _stage_report(spec, report)
    found = outcomes.outcome(spec, report, time.perf_counter() - start, "client", error, list(logs))
    if progress is not None and found.logs:
        progress.close()
    _emit(found)
    return found


def _stage_report(spec, report):
    """The stage's own ``report.json``, as the stage itself writes it in its report folder."""
    if spec.report_dir and report is not None:
        os.makedirs(spec.report_dir, exist_ok=True)
        report.write_json(os.path.join(spec.report_dir, "report.json"))


def _look_ahead(stages, options, results, progress):
    """Settle the stages that need no cluster; returns the indices still to run.

    Stops at the first stage with work to do, and as soon as looking at the rest
    here would take longer than starting a cluster (the mean time per stage so
    far, the first one's imports aside, times the stages left).
    """
    if options.force or options.on_existing == "overwrite":
        return list(range(len(stages)))
    since = None
    for i, spec in enumerate(stages):
        if since is not None and i > 1:
            per_stage = (time.monotonic() - since) / (i - 1)
            if per_stage * (len(stages) - i) > CLUSTER_START_SECONDS:
                return list(range(i, len(stages)))
        found = _look(spec, options, progress)
        if found is None:
            return list(range(i, len(stages)))
        results[i] = found
        since = since or time.monotonic()
        if progress is not None:
            progress.update(found)
    return []


def _with_output_folders(stages, dry_run):
    """Create each overlay's folder; a dry run writes nothing, so it reads missing ones as in place."""
    kept = []
    for spec in stages:
        folder = os.path.dirname(spec.output) if spec.output else None
        if folder and not dry_run:
            os.makedirs(folder, exist_ok=True)
        elif folder and not os.path.isdir(folder):
            spec = dataclasses.replace(spec, output=None)
        kept.append(spec)
    return kept


def _warn_shared_writes(batch):
    """Files several stages wrote in place: the stages share a layer, and the last write won."""
    writers = {}
    for outcome in batch.stages:
        for path in outcome.written:
            writers.setdefault(path, []).append(outcome.stage)
    for path, stages in writers.items():
        if len(stages) > 1:
            log.warning("%s was written by %d stages (%s): they share this layer, so in place the "
                        "last one to finish won; use --output-dir for characters that share "
                        "garment layers", path, len(stages), ", ".join(stages[:3]))


def _emit(outcome):
    """The stage's captured log records, through this process's logging."""
    for level, message in outcome.logs:
        log.log(level, "%s: %s", outcome.stage, message)


def run_batch(paths, *, output_dir=None, workers=None, scheduler=None, report=None,
              report_dir=None, options=None, retries=2, progress=None, debug=False):
    """Run every stage named by ``paths``.

    Parameters
    ----------
    paths : sequence of str
        Stage files and directories (see :mod:`.stages`).
    output_dir : str, optional
        One overlay per stage there; default: edit each stage in place.
    workers : int, optional
        Worker processes of the embedded cluster (default: the cores).
    scheduler : str, optional
        Address of an existing Dask scheduler instead.
    report : str, optional
        JSON report file.
    report_dir : str, optional
        Review page ``index.html``, ``report.json`` and each stage's pictures.
    options : StageOptions, optional
    retries : int
        Attempts after the first when a worker dies under a stage (embedded cluster).
    progress : Progress, optional
    debug : bool

    Returns
    -------
    BatchReport

    Raises
    ------
    BatchError
        The cluster cannot be started or reached.
    """
    from .engine import engine, warm_up

    options = options or StageOptions()
    stages = _with_output_folders(find_stages(paths, output_dir, report_dir), options.dry_run)
    results = [None] * len(stages)
    if progress is not None:
        progress.total = len(stages)
    todo = _look_ahead(stages, options, results, progress)
    if todo:
        if not scheduler:
            warm_up()  # its imports run while this process imports Dask
        with engine(workers, scheduler, stage_memory=options.limits.memory, retries=retries,
                    quality=options.quality or bool(report_dir), debug=debug) as running:
            if progress is not None:
                progress.running()
            for k, found in running.run([stages[i] for i in todo], options):
                results[todo[k]] = found
                if progress is not None and found.logs:
                    progress.close()  # the stage's warnings print on lines of their own
                _emit(found)
                if progress is not None:
                    progress.update(found)
    batch = outcomes.BatchReport(results)
    _warn_shared_writes(batch)
    if report:
        batch.write_json(report)
    if report_dir:
        batch.write_json(os.path.join(report_dir, "report.json"))
        write_review(batch, report_dir)
    return batch
