"""What happened to each stage of a batch: plain data, written as the ``--report`` JSON.

The JSON is ``{"stages": [...], "counts": {...}}``; each stage is
``{"stage": <path as given>, "status": "done" | "up-to-date" | "failed",
"garments": [the single-stage garment reports]}``, plus ``"error"`` (one line
naming the prim) when it failed. ``counts`` has one entry per status.
"""

import contextlib
import dataclasses
import json
import logging
import os
import tempfile
import threading

#: Every status a stage can end in.
STAGE_STATUSES = ("done", "up-to-date", "failed")
#: Garment statuses that mean work was done on the stage.
_WORK_STATUSES = ("bound", "dry-run")


@dataclasses.dataclass
class StageOutcome:
    """One stage's result.

    Attributes
    ----------
    stage : str
        The stage path as given.
    status : str
        One of ``STAGE_STATUSES``.
    error : str
        The one-line message when failed (naming the prim as ``<path>`` when one is at
        fault; the stage's own path is in ``stage``), else empty.
    garments : list of dict
        ``GarmentReport.to_dict()`` of each garment.
    written : list of str
        Files replaced on disk.
    seconds : float
        Wall time of the stage where it ran.
    where : str
        ``client`` (found up to date or failing before any worker was needed) or
        the worker's address.
    relative : str
        Stage path relative to the common folder of the batch.
    report_dir : str or None
        The stage's own report folder.
    logs : list of (int, str)
        Warnings (and with ``--debug`` everything) logged while it ran: level, message.
    """

    stage: str
    status: str
    error: str = ""
    garments: list = dataclasses.field(default_factory=list)
    written: list = dataclasses.field(default_factory=list)
    seconds: float = 0.0
    where: str = ""
    relative: str = ""
    report_dir: object = None
    logs: list = dataclasses.field(default_factory=list)

    def to_dict(self):
        """The stage's entry in the JSON report."""
        data = {"stage": self.stage, "status": self.status}
        if self.status == "failed":
            data["error"] = self.error
        data["garments"] = list(self.garments)
        return data


def outcome(spec, report, seconds, where, error=None, logs=()):
    """A ``StageOutcome`` from a stage's ``StageReport`` (None when it failed before one).

    Parameters
    ----------
    spec : StageSpec
    report : StageReport or None
    seconds : float
    where : str
    error : str, optional
        Set when the stage failed.
    logs : sequence of (int, str)
    """
    garments = [g.to_dict() for g in report.garments] if report is not None else []
    written = list(report.written) if report is not None else []
    if error is None and report is not None and not report.ok:
        failed = next(g for g in report.garments if g.status == "failed")
        error = f"<{failed.path}>: {failed.reason}"
    if error is not None:
        # The stage is named in "stage"; a message opening with its absolute path says it twice.
        error = error.removeprefix(f"{spec.path}: ")
        status = "failed"
    elif written or any(g["status"] in _WORK_STATUSES for g in garments):
        status = "done"
    else:
        status = "up-to-date"
    return StageOutcome(spec.given, status, error or "", garments, written, float(seconds), where,
                        spec.relative, spec.report_dir, list(logs))


def failed(spec, error, where="", seconds=0.0):
    """A failed ``StageOutcome`` with no garment reports (the stage never ran to a report)."""
    return StageOutcome(spec.given, "failed", error, seconds=float(seconds), where=where,
                        relative=spec.relative, report_dir=spec.report_dir)


@dataclasses.dataclass
class BatchReport:
    """Every stage's outcome, in the order the stages were given."""

    stages: list = dataclasses.field(default_factory=list)

    def counts(self):
        """Status -> number of stages."""
        return {s: sum(o.status == s for o in self.stages) for s in STAGE_STATUSES}

    @property
    def ok(self):
        """True when every stage is done or up to date."""
        return all(o.status != "failed" for o in self.stages)

    def to_dict(self):
        """The JSON report."""
        return {"stages": [o.to_dict() for o in self.stages], "counts": self.counts()}

    def write_json(self, path):
        """Write :meth:`to_dict` to ``path`` (through a sibling temp file)."""
        path = os.path.abspath(os.fspath(path))
        directory = os.path.dirname(path)
        os.makedirs(directory, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", dir=directory)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                json.dump(self.to_dict(), handle, indent=2, sort_keys=False)
                handle.write("\n")
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)


# --------------------------------------------------------------------------- logs

_PACKAGE = "usd_skin_transfer"
_collecting = threading.local()


class StageLog(logging.Handler):
    """Keeps the records logged by the stage running in this thread (see :func:`collecting`).

    Progress records (the single-stage command's live line) are dropped.
    """

    def emit(self, record):
        records = getattr(_collecting, "records", None)
        if records is None or hasattr(record, "progress") or hasattr(record, "stage"):
            return
        if record.levelno >= _collecting.level:
            records.append((record.levelno, record.getMessage()))


@contextlib.contextmanager
def collecting(level=logging.WARNING):
    """Collect this thread's records at ``level`` and above into the yielded list
    (a :class:`StageLog` must be among the package logger's handlers)."""
    _collecting.records, _collecting.level = [], level
    try:
        yield _collecting.records
    finally:
        _collecting.records = None


@contextlib.contextmanager
def captured(level=logging.WARNING):
    """:func:`collecting`, with the package's own handlers set aside meanwhile."""
    package = logging.getLogger(_PACKAGE)
    saved = (list(package.handlers), package.propagate)
    package.handlers[:] = [StageLog(logging.DEBUG)]
    package.propagate = False
    try:
        with collecting(level) as records:
            yield records
    finally:
        package.handlers[:], package.propagate = saved
