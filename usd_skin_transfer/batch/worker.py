"""What runs on a batch worker: its one-time set-up, and one stage per task.

:class:`WorkerSetup` is registered with the cluster, so every worker (started
now, later, or again after a crash) imports the pipeline once, turns on the
process-wide body-surface cache, and collects its log records per task instead
of printing them. Numba is loaded by the first stage that needs it and stays
loaded for the worker's life, as does every body surface the cache keeps.

:func:`run_stage` is the task: one stage through ``transfer_stage``, under the
stage's time and memory limits, every failure turned into a failed
:class:`~.outcomes.StageOutcome` (a worker that dies is Dask's to retry).
"""

import dataclasses
import logging
import sys
import threading
import time

from distributed import WorkerPlugin, get_worker

from ..core.surface_cache import SURFACES
from ..errors import SkinTransferError
from . import outcomes
from .limits import StageLimitExceeded, limited

#: Scheduler event topic: a stage over a limit, in case its worker is ended for it.
LIMIT_TOPIC = "usd-skin-transfer-limits"
#: Body surfaces a worker keeps.
SURFACES_PER_WORKER = 8
#: One stage at a time per process, whatever threads the worker was started with: the
#: limits measure the process, the body surfaces and USD's diagnostics are shared.
_ONE_STAGE_AT_A_TIME = threading.Lock()

_PACKAGE = "usd_skin_transfer"


class WorkerSetup(WorkerPlugin):
    """Per-worker set-up for batch stages (a Dask worker plugin).

    Parameters
    ----------
    version : str
        The client's ``usd_skin_transfer.__version__``; a worker with another
        version refuses to run stages (its digests would differ).
    quality : bool
        Also import what quality figures and pictures need.
    """

    name = "usd-skin-transfer"

    def __init__(self, version, quality=False):
        self.version, self.quality = version, quality

    def setup(self, worker):
        from .. import __version__

        if __version__ != self.version:
            raise RuntimeError(f"worker {worker.address} has usd_skin_transfer {__version__}, "
                               f"the client {self.version}")
        # USD, the schema, the validators and the numeric core once per process, before the
        # first stage: an import a stage's limit cut short could leave a module half made.
        import usd_skin_transfer.core.transfer  # noqa: F401

        from ..usd import diagnostics, pipeline, verification  # noqa: F401

        verification.load_validators()
        if self.quality:  # --quality, --report-dir: the metrics, the test poses, matplotlib
            from ..quality import baselines, evaluation, pictures, poses  # noqa: F401

            try:
                import matplotlib.backends.backend_agg  # noqa: F401 - what pictures draw with
            except ImportError:
                pass  # no pictures: each stage logs why

        SURFACES.resize(SURFACES_PER_WORKER)
        sys.unraisablehook = _quiet_limits(sys.unraisablehook)
        package = logging.getLogger(_PACKAGE)
        package.handlers[:] = [outcomes.StageLog(logging.DEBUG)]
        package.setLevel(logging.DEBUG)
        package.propagate = False
        if worker.state.nthreads > 1:
            logging.getLogger(__name__).info(
                "worker %s has %d threads; it still runs one stage at a time (start it with "
                "--nthreads 1)", worker.address, worker.state.nthreads)


def _quiet_limits(default):
    """An unraisable-exception hook that drops a stop raised where Python cannot propagate it.

    A garbage-collector callback running in the stage's thread when the limit hits
    swallows the raise (it is raised again shortly); printing it would only be noise.
    """
    def hook(unraisable):
        if not isinstance(unraisable.exc_value, StageLimitExceeded):
            default(unraisable)
    return hook


def _where():
    try:
        return get_worker().address
    except ValueError:  # run in-process (tests)
        return "local"


def _announce(spec):
    """Tell the scheduler a stage hit a limit, in case its worker is ended for it.

    The worker is looked up here, in the task's thread; the watchdog's thread calls
    the result (``log_event`` is safe from any thread).
    """
    try:
        worker = get_worker()
    except ValueError:  # run in-process (tests)
        return lambda reason: None
    return lambda reason: worker.log_event(LIMIT_TOPIC, {"stage": spec.given, "reason": reason})


def _resolved(limits):
    """``limits`` with an ``auto`` memory limit made 90 % of this worker's own limit (or none)."""
    if limits.memory != "auto":
        return limits
    try:
        own = get_worker().memory_manager.memory_limit
    except ValueError:  # run in-process (tests)
        own = None
    return dataclasses.replace(limits, memory=int(own * 0.9) if own else None)


def _transfer(spec, options):
    """(StageReport or None, error or None) of one stage; raises only on a limit."""
    from ..usd.diagnostics import usd_diagnostics_logged
    from ..usd.pipeline import transfer_stage

    try:
        with usd_diagnostics_logged():
            report = transfer_stage(spec.path, spec.output, settings=options.settings,
                                    on_existing=options.on_existing, dry_run=options.dry_run,
                                    report_dir=spec.report_dir, quality=options.quality,
                                    cli_overrides=options.overrides, force=options.force,
                                    variants=options.variants,
                                    max_combinations=options.max_combinations)
        return report, None
    except SkinTransferError as exc:
        return getattr(exc, "report", None), str(exc)


def run_stage(spec, options):
    """One stage of the batch (the Dask task), one at a time in this process.

    Parameters
    ----------
    spec : StageSpec
    options : StageOptions

    Returns
    -------
    StageOutcome
    """
    with _ONE_STAGE_AT_A_TIME:
        return _run_stage(spec, options)


def _run_stage(spec, options):
    start = time.perf_counter()
    report = error = None
    watch = limited(_resolved(options.limits), _announce(spec))
    with outcomes.collecting(logging.DEBUG if options.debug else logging.WARNING) as logs:
        try:
            with watch:
                try:
                    report, error = _transfer(spec, options)
                except Exception as exc:  # noqa: BLE001 - one stage's bug must not end the batch
                    logging.getLogger(__name__).debug("internal error", exc_info=True)
                    error = f"internal error: {type(exc).__name__}: {exc}"
        except StageLimitExceeded:
            report, error = None, "stopped"
        finally:
            watch.end()  # again, in case the block's own end was cut short
        if watch.reason:
            done = report.written if report is not None and error is None else []
            error = (f"{watch.reason}; it finished anyway, {len(done)} file(s) written" if done
                     else f"{watch.reason}; stopped")
    return outcomes.outcome(spec, report, time.perf_counter() - start, _where(), error, list(logs))
