"""Per-stage time and memory limits inside a long-lived worker process.

A stage runs in a worker thread, where Python cannot be stopped from outside.
While it runs, a watchdog thread samples the elapsed time and the process's
resident memory. Past a limit it raises :class:`StageLimitExceeded` in the
stage's thread (``PyThreadState_SetAsyncExc``): the stage stops at its next
Python instruction, its in-memory edits are discarded and it is reported
failed; the worker lives on. A thread replacing files is left to finish first
(``saving.in_save_section``), so a stage is never cut off between two replaces.
Python drops what is raised inside a garbage-collector callback, and USD's
module loader catches it, so the raise is repeated every :data:`POLL_SECONDS`
while the stage runs on; a stage that hit a limit is failed even if it finished.

Two backstops for a stage stuck inside one long C call, where no Python
instruction ever runs: a stage still running ``grace`` seconds past its time
limit makes ``faulthandler`` end the whole process (Dask then runs the task
again elsewhere, within its bounded retries), and a worker's nanny ends a
worker that outgrows its own memory limit. One stage at a time per process
(the batch worker makes sure of it): the limits measure the process, and
``faulthandler`` keeps one timer.
"""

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
#: Seconds between two raises when a stage swallowed the first one (USD's own
#: module loader, say, catches what is raised while it imports).
RAISE_AGAIN_SECONDS = POLL_SECONDS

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


class Watch:
    """The watchdog of one running stage (see :func:`limited`)."""

    #: Raises after which a stage that keeps swallowing them is left to ``faulthandler``.
    MAX_RAISES = 25
    _active = {}  # thread id -> its Watch, so a leftover one is stopped by the next stage

    def __init__(self, limits, thread_id, on_exceeded):
        self.limits, self.thread_id, self.on_exceeded = limits, thread_id, on_exceeded
        self.lock = threading.Lock()
        self.finished = threading.Event()
        self.kind = None
        self.raises = 0
        self.start = time.monotonic()
        self.process = psutil.Process(os.getpid())
        self.thread = threading.Thread(target=self._run, name="usd-skin-transfer-limits", daemon=True)
        self.sink = None

    @property
    def reason(self):
        """``"exceeded its time limit of 60 s"`` once a limit was hit, else None."""
        return self.limits.describe(self.kind) if self.kind else None

    def begin(self):
        """Stop what an earlier stage of this thread left running, arm the limits."""
        leftover = Watch._active.get(self.thread_id)
        if leftover is not None:
            leftover.end()
        Watch._active[self.thread_id] = self
        if self.limits.seconds is not None:
            self.sink = open(os.devnull, "w")  # noqa: SIM115 - closed by end()
            faulthandler.dump_traceback_later(self.limits.seconds + self.limits.grace, exit=True,
                                              file=self.sink)
        self.thread.start()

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
            self.raises += 1
            return True

    def _pause(self):
        """Until the next sample: the poll interval, or less when the time limit is nearer."""
        if self.limits.seconds is None:
            return POLL_SECONDS
        left = self.limits.seconds - (time.monotonic() - self.start)
        return min(POLL_SECONDS, max(left, 0.001))

    def _run(self):
        last = None
        while not self.finished.wait(self._pause()):
            kind = self.kind or self._exceeded()
            if kind is None:
                continue
            if self.kind is None:
                self.kind = kind
                self.on_exceeded(self.reason)
            due = last is None or time.monotonic() - last > RAISE_AGAIN_SECONDS
            if due and self.raises < self.MAX_RAISES and self._raise():
                last = time.monotonic()

    def __enter__(self):
        try:
            self.begin()
        except BaseException:
            self.end()  # a limit hit while arming: nothing may stay armed
            raise
        return self

    def __exit__(self, *exc):
        self.end()
        return False

    def end(self):
        """The stage is over: no raise from now on, a pending one withdrawn (idempotent)."""
        while True:
            try:
                with self.lock:
                    self.finished.set()
                    _set_async_exc(self.thread_id, None)
                break
            except StageLimitExceeded:
                continue  # raised just before it stopped: the stage is over anyway
        if self.sink is not None:
            faulthandler.cancel_dump_traceback_later()
            self.sink.close()
            self.sink = None
        if Watch._active.get(self.thread_id) is self:
            del Watch._active[self.thread_id]
        if self.thread.is_alive() and self.thread is not threading.current_thread():
            self.thread.join()


def limited(limits, on_exceeded=lambda reason: None):
    """A :class:`Watch` of the calling thread: run the stage in ``with`` it.

    Parameters
    ----------
    limits : StageLimits
    on_exceeded : callable
        Called once, from the watchdog thread, with the reason (``"exceeded ..."``).

    Returns
    -------
    Watch
        ``.reason`` once a limit was hit. Out of the ``with``, ``StageLimitExceeded``
        when the block was stopped. A block that swallowed every raise (USD's module
        loader or a garbage-collector callback can) and ran to its end raises
        nothing: read ``.reason``. Make it before the ``with``, so it is at hand
        even when a limit is hit as the block starts.
    """
    return Watch(limits, threading.get_ident(), on_exceeded)
