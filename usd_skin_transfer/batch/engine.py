"""The Dask side of a batch: an embedded LocalCluster or an existing scheduler.

:func:`engine` starts (or connects to) the cluster, registers
:class:`~.worker.WorkerSetup` on every worker, and yields an :class:`Engine`
that runs one task per stage and hands back each stage's outcome as it
completes. Nothing here is home-made scheduling: Dask places the tasks, and a
task whose worker dies (killed, out of memory) runs again on another worker,
up to the scheduler's ``allowed-failures`` (``--retries`` for the embedded
cluster; an external scheduler keeps its own setting, 3 by default). A stage
whose every attempt lost its worker is reported failed; the others go on.

The embedded cluster runs one single-threaded worker process per core, its
workers forked from a server process that has imported the numeric core once
(USD itself is imported in each worker: its thread pool does not survive a
fork), with Dask's spilling and pausing off (a stage's memory is its own) and
a memory limit per worker a little above the per-stage one, at which the
nanny ends and replaces a runaway worker.
"""

import contextlib
import dataclasses
import logging
import multiprocessing
import os
import time
import uuid

from .. import __version__
from ..errors import BatchError
from . import outcomes

log = logging.getLogger(__name__)

#: Modules the embedded cluster's fork server imports once for all its workers.
#: No ``pxr``: USD's thread pool would not survive the fork.
FORK_PRELOAD = ("distributed", "numpy", "scipy.sparse", "igl", "usd_skin_transfer.core.transfer")
#: The nanny ends a worker above this fraction of its memory limit (Dask's default).
_TERMINATE_FRACTION = 0.95


def default_workers():
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def total_memory():
    """Physical memory in bytes."""
    import psutil

    return psutil.virtual_memory().total


@dataclasses.dataclass
class Engine:
    """A running cluster and its client."""

    client: object
    address: str
    workers: int
    limit_reasons: dict = dataclasses.field(default_factory=dict)

    def run(self, stages, options):
        """Run every stage; yields ``(index, StageOutcome)`` as each completes.

        Parameters
        ----------
        stages : sequence of StageSpec
        options : StageOptions
        """
        from distributed import as_completed

        from .worker import run_stage

        batch = uuid.uuid4().hex[:12]  # keys are global on a shared scheduler
        futures = {self.client.submit(run_stage, spec, options, pure=False,
                                      key=f"stage-{batch}-{i}-{os.path.basename(spec.path)}"): i
                   for i, spec in enumerate(stages)}
        for future in as_completed(futures):
            i = futures[future]
            yield i, self._outcome(future, stages[i])
            future.release()

    def _outcome(self, future, spec):
        from distributed.scheduler import KilledWorker

        try:
            return future.result()
        except KilledWorker as exc:
            why = self.limit_reasons.get(spec.given)
            detail = f"; it {why}" if why else " (killed, out of memory or crashed)"
            return outcomes.failed(spec, f"every worker that ran it died "
                                         f"({exc.allowed_failures + 1} attempts){detail}")
        except Exception as exc:  # noqa: BLE001 - a cluster failure is this stage's failure
            return outcomes.failed(spec, f"could not run on the cluster: {type(exc).__name__}: {exc}")

    def _limit_event(self, event):
        _, message = event
        self.limit_reasons[message["stage"]] = message["reason"]


def _configure(retries, worker_memory):
    import dask

    return dask.config.set({
        "distributed.scheduler.allowed-failures": int(retries),
        "distributed.worker.memory.target": False,
        "distributed.worker.memory.spill": False,
        "distributed.worker.memory.pause": False,
        "distributed.worker.memory.terminate": _TERMINATE_FRACTION if worker_memory else False,
        "distributed.worker.multiprocessing-method": "forkserver" if _forkserver() else "spawn",
    })


def _forkserver():
    return "forkserver" in multiprocessing.get_all_start_methods()


def warm_up():
    """Start the embedded cluster's fork server now: its imports run in a process of
    their own while this one imports Dask."""
    if _forkserver():
        from multiprocessing import forkserver

        multiprocessing.get_context("forkserver").set_forkserver_preload(list(FORK_PRELOAD))
        forkserver.ensure_running()


def _fork_preload():
    from multiprocessing import forkserver

    from distributed.utils import get_mp_context

    context = get_mp_context()  # Dask sets its own preload list on the first call
    if context.get_start_method() == "forkserver":
        dasks = list(getattr(forkserver._forkserver, "_preload_modules", None) or ())
        context.set_forkserver_preload(list(dict.fromkeys(dasks + list(FORK_PRELOAD))))


def _local_cluster(workers, worker_memory, debug):
    from distributed import LocalCluster

    _fork_preload()
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address="127.0.0.1:0",
                        memory_limit=worker_memory or 0,
                        silence_logs=logging.WARNING if debug else logging.ERROR)


#: How long a closing embedded cluster waits for nannies to finish restarting dead workers.
_SETTLE_SECONDS = 15.0


@contextlib.contextmanager
def _closed_after(cluster, workers):
    """``cluster`` for the block, closed after it even where Dask's shutdown trips.

    A nanny still restarting a worker that died (the task that killed it has been
    reported already) can fail the cluster's close with "can only join a started
    process" (dask/distributed#3955), and a second close then waits forever. So
    the close waits for the restarted workers to register first, and a close that
    still fails does not fail the batch: every stage's outcome is known by then.
    """
    try:
        yield cluster
    finally:
        deadline = time.monotonic() + _SETTLE_SECONDS
        while len(cluster.scheduler_info.get("workers", {})) < workers and time.monotonic() < deadline:
            time.sleep(0.1)
        try:
            cluster.close()
        except Exception as exc:  # noqa: BLE001 - Dask's own shutdown race, after the work
            log.debug("closing the embedded Dask cluster: %s: %s", type(exc).__name__, exc)


def _setup_workers(client, quality):
    from .worker import WorkerSetup

    try:
        client.register_plugin(WorkerSetup(__version__, quality))
    except Exception as exc:  # noqa: BLE001 - whatever the workers raised, in one line
        raise BatchError(f"the workers cannot run usd_skin_transfer {__version__} stages: "
                         f"{type(exc).__name__}: {exc} (install the same version on every worker)"
                         ) from None


@contextlib.contextmanager
def engine(workers=None, scheduler=None, *, stage_memory=None, retries=2, quality=False,
           debug=False):
    """The cluster to run stages on, for the duration of the block.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the embedded cluster; default: the cores available.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``) instead.
    stage_memory : int, optional
        Per-stage memory limit in bytes; the embedded cluster's workers get a
        memory limit just above it.
    retries : int
        Attempts after the first for a task whose worker died (embedded cluster).
    quality : bool
        Stages compute quality figures or pictures (workers import for them up front).
    debug : bool
        Let Dask's own warnings through.

    Yields
    ------
    Engine

    Raises
    ------
    BatchError
        The cluster cannot be started or reached, or its workers cannot import us.
    """
    from distributed import Client

    from .worker import LIMIT_TOPIC

    dask_log = logging.getLogger("distributed")
    with contextlib.ExitStack() as stack:
        stack.callback(dask_log.setLevel, dask_log.level)
        if not debug:
            dask_log.setLevel(logging.ERROR)
        if scheduler:
            try:
                # Waits up to Dask's distributed.comm.timeouts.connect (30 s by default).
                client = stack.enter_context(Client(scheduler))
            except (OSError, TimeoutError) as exc:
                raise BatchError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
            count = len(client.scheduler_info().get("workers", {}))
        else:
            count = workers or default_workers()
            worker_memory = int(stage_memory / _TERMINATE_FRACTION * 1.05) if stage_memory else None
            stack.enter_context(_configure(retries, worker_memory))
            cluster = stack.enter_context(_closed_after(_local_cluster(count, worker_memory, debug), count))
            client = stack.enter_context(Client(cluster))
        _setup_workers(client, quality)
        running = Engine(client, scheduler or client.scheduler.address, count)
        client.subscribe_topic(LIMIT_TOPIC, running._limit_event)
        yield running
