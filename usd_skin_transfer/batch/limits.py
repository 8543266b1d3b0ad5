"""Per-stage time and memory limits inside a long-lived worker process.

A stage runs in a worker thread, where Python cannot be stopped from outside.
While it runs, a watchdog thread samples the elapsed time and the process's
resident memory. Past a limit it raises :class:`StageLimitExceeded` in the
stage's thread (``PyThreadState_SetAsyncExc``): the stage stops at its next
Python instruction, its in-memory edits are discarded and it is reported
failed; the worker lives on. A thread replacing files is left to finish first
(``saving.in_save_section``), so a stage is never cut off between two replaces.

Two backstops for a stage stuck inside one long C call, where no Python
instruction ever runs: a stage still running ``grace`` seconds past its time
limit makes ``faulthandler`` end the whole process (Dask then runs the task
again elsewhere, within its bounded retries), and a worker's nanny ends a
worker that outgrows its own memory limit. Run one thread per worker process:
the limits measure the process, and ``faulthandler`` keeps one timer.
"""

import contextlib
import ctypes
import dataclasses
import faulthandler
import os
import threading
import time

import psutil

from ..usd import saving

#: Seconds between two samples of time and memory.
POLL_SECONDS = 0.05
#: Seconds between two raises when a stage swallowed the first one.
RAISE_AGAIN_SECONDS = 1.0

_set_async_exc = ctypes.pythonapi.PyThreadState_SetAsyncExc
_set_async_exc.argtypes = (ctypes.c_ulong, ctypes.c_void_p)
_set_async_exc.restype = ctypes.c_int


class StageLimitExceeded(BaseException):
    """Raised in a stage's thread past its time or memory limit.

    A ``BaseException``, like ``KeyboardInterrupt``, so that no ``except
    Exception`` in the stage's code takes it for an ordinary failure.
    """


@dataclasses.dataclass(frozen=True)
class StageLimits:
    """Limits of one stage.

    Attributes
    ----------
    seconds : float or None
        Wall time; None for no limit.
    memory : int or None
        Resident memory of the worker process, bytes; None for no limit.
    grace : float
        Seconds past the time limit after which the process is ended.
    """

    seconds: object = None
    memory: object = None
    grace: float = 30.0

    def describe(self, kind):
        if kind == "time":
            return f"exceeded its time limit of {self.seconds:g} s"
        return f"exceeded its memory limit of {self.memory / 2**30:.3g} GiB"


class _Watch:
    """The watchdog of one running stage."""

    def __init__(self, limits, thread_id, on_exceeded):
        self.limits, self.thread_id, self.on_exceeded = limits, thread_id, on_exceeded
        self.lock = threading.Lock()
        self.finished = threading.Event()
        self.reason = None
        self.start = time.monotonic()
        self.process = psutil.Process(os.getpid())
        self.thread = threading.Thread(target=self._run, name="usd-skin-transfer-limits", daemon=True)

    def _exceeded(self):
        if self.limits.seconds is not None and time.monotonic() - self.start > self.limits.seconds:
            return "time"
        if self.limits.memory is not None and self.process.memory_info().rss > self.limits.memory:
            return "memory"
        return None

    def _raise(self):
        """Raise in the stage's thread unless it is saving or done; True when raised."""
        with self.lock, saving.SAVE_SECTION_LOCK:
            if self.finished.is_set() or saving.in_save_section(self.thread_id):
                return False
            _set_async_exc(self.thread_id, id(StageLimitExceeded))
            return True

    def _run(self):
        last = None
        while not self.finished.wait(POLL_SECONDS):
            kind = self.reason or self._exceeded()
            if kind is None:
                continue
            if self.reason is None:
                self.reason = kind
                self.on_exceeded(self.limits.describe(kind))
            if (last is None or time.monotonic() - last > RAISE_AGAIN_SECONDS) and self._raise():
                last = time.monotonic()

    def stop(self):
        """The stage is over: no raise from now on, and a pending one is withdrawn."""
        with self.lock:
            self.finished.set()
            _set_async_exc(self.thread_id, None)


@contextlib.contextmanager
def limited(limits, on_exceeded=lambda reason: None, traceback_file=None):
    """Run the block under ``limits``; yields a callable giving the limit hit, or None.

    Parameters
    ----------
    limits : StageLimits
    on_exceeded : callable
        Called once, from the watchdog thread, with the reason (``"exceeded ..."``).
    traceback_file : file, optional
        Where ``faulthandler`` writes the stacks before ending a stuck process
        (default: ``os.devnull``).

    Raises
    ------
    StageLimitExceeded
        Out of the block, when a limit was hit.
    """
    watch = _Watch(limits, threading.get_ident(), on_exceeded)
    sink = None
    if limits.seconds is not None:
        sink = traceback_file or open(os.devnull, "w")  # noqa: SIM115 - closed below
        faulthandler.dump_traceback_later(limits.seconds + limits.grace, exit=True, file=sink)
    watch.thread.start()
    try:
        yield lambda: limits.describe(watch.reason) if watch.reason else None
    finally:
        while True:
            try:
                watch.stop()
                break
            except StageLimitExceeded:
                continue  # raised just before it stopped: the block is over anyway
        if sink is not None:
            faulthandler.cancel_dump_traceback_later()
            if traceback_file is None:
                sink.close()
        watch.thread.join()
