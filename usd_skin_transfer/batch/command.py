"""``usdskintransfer batch``: the command line's arguments turned into :func:`.runner.run_batch`.

The parser lives with the others in :mod:`usd_skin_transfer.cli`; this module
turns its limits into :class:`~.limits.StageLimits`, runs the batch with a
progress line on terminals, and prints one line per failed stage and a total.
"""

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
        print(f"{prog}: {len(batch.stages)} stages: {counts['done']} done, "
              f"{counts['up-to-date']} up to date, {counts['failed']} failed", file=sys.stderr)
    return 0 if batch.ok else 1
