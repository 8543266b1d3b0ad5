"""``usdskintransfer batch``: its arguments, and their run through :func:`.runner.run_batch`.

:mod:`usd_skin_transfer.cli` dispatches here with the flag groups every command
shares; this module adds the batch's own, turns its limits into
:class:`~.limits.StageLimits`, runs the batch with a progress line on
terminals, and prints one line per failed stage and a total.
"""

import argparse
import re
import sys

from ..errors import SkinTransferError
from .limits import StageLimits
from .progress import Progress
from .runner import run_batch
from .stages import StageOptions

#: Share of a worker's memory a stage may use by default.
DEFAULT_MEMORY_SHARE = 0.9
#: Smallest per-stage memory limit: a worker holds about 250 MiB before its first stage.
MIN_MEMORY = 512 * 2**20

_UNITS = {"": 1, "b": 1, "k": 2**10, "kb": 10**3, "kib": 2**10, "m": 2**20, "mb": 10**6, "mib": 2**20,
          "g": 2**30, "gb": 10**9, "gib": 2**30, "t": 2**40, "tb": 10**12, "tib": 2**40}


def parse_size(text):
    """Bytes in ``text`` (``8GiB``, ``512MB``, ``4g``, ``1000000``); raises ValueError.

    Returns
    -------
    int
    """
    match = re.fullmatch(r"\s*([0-9.]+)\s*([a-zA-Z]*)\s*", str(text))
    if not match or match.group(2).lower() not in _UNITS:
        raise ValueError(f"not a size: {text!r} (try 8GiB or 512MB)")
    return int(float(match.group(1)) * _UNITS[match.group(2).lower()])


def batch_limits(seconds, memory, workers=None, scheduler=None):
    """Per-stage limits from the command line's values.

    Parameters
    ----------
    seconds : float
        0 for none.
    memory : str
        A size, ``0`` for none, or ``auto``: 90 % of each worker's share of the
        machine (embedded cluster) or of each worker's own memory limit
        (``--scheduler``).
    workers : int, optional
    scheduler : str, optional

    Returns
    -------
    StageLimits
    """
    from .engine import default_workers, total_memory

    if seconds < 0:
        raise ValueError("--time-limit must be >= 0")
    if str(memory).lower() == "auto":
        share = "auto" if scheduler else int(
            total_memory() / (workers or default_workers()) * DEFAULT_MEMORY_SHARE)
    else:
        share = parse_size(memory) or None
        if share is not None and share < MIN_MEMORY:
            raise ValueError(f"--memory-limit must be at least {MIN_MEMORY // 2**20} MiB (a worker "
                             "process alone holds about 250 MiB), or 0 for none")
    return StageLimits(seconds=seconds or None, memory=share)


def batch_parser(prog, shared):
    """The ``batch`` subcommand's parser; ``shared``: functions adding the common flag groups."""
    parser = argparse.ArgumentParser(
        prog=f"{prog} batch", description="Bind the garments of many stages on Dask, each stage "
        "all or nothing; stages whose bindings are up to date are left alone.")
    parser.add_argument("paths", nargs="+", metavar="PATH",
                        help="stage file, or a directory: its root layers, recursively")
    parser.add_argument("--output-dir", metavar="DIR",
                        help="one overlay per stage here, under its path relative to the inputs' "
                             "common folder (default: edit each stage in place)")
    engine = parser.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=int, metavar="N",
                        help="worker processes of the embedded Dask cluster (default: the cores)")
    engine.add_argument("--scheduler", metavar="ADDRESS",
                        help="submit to an existing Dask scheduler, e.g. tcp://host:8786")
    parser.add_argument("--report", metavar="FILE", help="write the batch's JSON report")
    parser.add_argument("--report-dir", metavar="DIR",
                        help="write index.html (the review page), report.json and pictures here")
    parser.add_argument("--quality", action="store_true", help="compute quality metrics into the report")
    parser.add_argument("--dry-run", action="store_true", help="compute and report, write nothing")
    parser.add_argument("--time-limit", type=float, default=3600.0, metavar="SECONDS",
                        help="per-stage wall time; a stage over it is stopped and reported failed "
                             "(default 3600, 0: none)")
    parser.add_argument("--memory-limit", default="auto", metavar="SIZE",
                        help="per-stage resident memory of its worker, e.g. 8GiB (default: 90%% of "
                             "the worker's share of the machine; 0: none)")
    parser.add_argument("--retries", type=int, default=2, metavar="N",
                        help="runs after the first of a stage whose worker died (embedded cluster)")
    for add in shared:
        add(parser)
    return parser


def parse_limits(parser, args):
    """``args.limits`` from ``--time-limit`` / ``--memory-limit``; bad values are usage errors."""
    if args.workers is not None and args.workers < 1:
        parser.error("--workers must be at least 1")
    if args.retries < 0:
        parser.error("--retries must be >= 0")
    try:
        args.limits = batch_limits(args.time_limit, args.memory_limit, args.workers, args.scheduler)
    except ValueError as exc:
        parser.error(str(exc))


def run_command(args, overrides, prog):
    """Run the batch the parsed ``args`` describe; returns the exit status."""
    options = StageOptions(overrides=overrides, on_existing=args.on_existing, force=args.force,
                           dry_run=args.dry_run, quality=args.quality, variants=args.variants,
                           max_combinations=args.max_combinations, limits=args.limits,
                           debug=args.debug)
    progress = None if args.quiet or args.debug else Progress(0, sys.stderr)
    try:
        batch = run_batch(args.paths, output_dir=args.output_dir, workers=args.workers,
                          scheduler=args.scheduler, report=args.report, report_dir=args.report_dir,
                          options=options, retries=args.retries, progress=progress,
                          debug=args.debug)
    except SkinTransferError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        # The cluster is closed; a stage cut off mid-save is completed by the next run.
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    finally:
        if progress is not None:
            progress.close()
    if not batch.stages:
        print(f"{prog}: no stages found in {' '.join(args.paths)}", file=sys.stderr)
    for outcome in batch.stages:
        if outcome.status == "failed":
            print(f"{prog}: error: {outcome.stage}: {outcome.error}", file=sys.stderr)
    if not args.quiet:
        counts = batch.counts()
        noun = "stage" if len(batch.stages) == 1 else "stages"
        print(f"{prog}: {len(batch.stages)} {noun}: {counts['done']} done, "
              f"{counts['up-to-date']} up to date, {counts['failed']} failed", file=sys.stderr)
    return 0 if batch.ok else 1
