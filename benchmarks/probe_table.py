"""The bar under nine probes at once: how the defaults hold on characters nobody tuned for.

Each probe changes every garment of every case the way another character might
(``_probes.py``): denser, looser, flared at the hem or at the top, a looser shoe,
sunk into a fuller body. For each, per half, the table gives the garments that
clear issue 13's checks on characters we do not have (tearing, p99, follow; no
garment refused), and in brackets the misses a baseline clears with the same
limits: the real losses (``_bar.cleared_by``). ``--set`` and ``--patch`` score
a variant the same way, so two tables compare a change over every probe.

Usage::

    python benchmarks/probe_table.py [--set FIELD=VALUE ...] [--patch MODULE.NAME=VALUE ...]
                                     [--laplacian ours|robust-laplacian] [--case NAME ...]
                                     [--probe NAME ...] [--jobs N] [--json out.json]
"""

import argparse
import concurrent.futures
import contextlib
import io
import json
import multiprocessing
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

import _ablation  # noqa: E402
import _bar  # noqa: E402
import quality  # noqa: E402

#: Each probe as the flags of ``quality.py`` that make it.
PROBES = {
    "as they are": [],
    "sub 1": ["--subdivide", "1"],
    "flare 1": ["--flare", "1"],
    "flare 2": ["--flare", "2"],
    "inflate 0.5": ["--inflate", "0.5"],
    "shoes 1": ["--inflate", "1", "--inflate-only", "Footwear", "Feet"],
    "flare-up 1": ["--flare-up", "1"],
    "sink 0.5": ["--inflate=-0.5"],
    "sink 1": ["--inflate=-1"],
}


def score(argv):
    """quality.py's rows for one probe (its flags ``argv``), its printing swallowed."""
    args = quality.parser().parse_args(argv)
    _ablation.apply_patches(args)
    with contextlib.redirect_stdout(io.StringIO()):
        return quality.run(args)


def tally(rows):
    """Per half: garments, those clearing the unseen checks, and the misses a baseline clears (names)."""
    out = {h: {"garments": 0, "clear": 0, "lost": []} for h in _bar.HALVES}
    for row in map(_bar.on_unseen_checks, rows):
        half = out[row["half"]]
        half["garments"] += 1
        if _bar.passes(row):
            half["clear"] += 1
        elif baselines := _bar.cleared_by(row):
            half["lost"].append(f"{row['garment'].rsplit('/', 1)[-1]} ({', '.join(baselines)})")
    return out


def table(tallies):
    """Markdown: one column a probe, then the totals; cells ``A·B (lost A·lost B)``."""
    def cell(t):
        return f"{t['A']['clear']}·{t['B']['clear']} ({len(t['A']['lost'])}·{len(t['B']['lost'])})"
    total = {h: {"clear": sum(t[h]["clear"] for t in tallies.values()),
                 "lost": [x for t in tallies.values() for x in t[h]["lost"]]} for h in _bar.HALVES}
    lines = ["| " + " | ".join([*tallies, "all"]) + " |", "|---" * (len(tallies) + 1) + "|",
             "| " + " | ".join([*(cell(t) for t in tallies.values()), cell(total)]) + " |"]
    return "\n".join(lines)


def main(argv=None):
    command = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    command.add_argument("--case", nargs="*", help="only these case names")
    command.add_argument("--jobs", type=int, default=2, help="probes scored side by side (processes)")
    command.add_argument("--json", type=Path, help="also write the tallies to this JSON file")
    command.add_argument("--probe", action="append", choices=sorted(PROBES), help="only these probes")
    _ablation.add_arguments(command)
    args = command.parse_args(argv)
    probes = {name: flags for name, flags in PROBES.items() if not args.probe or name in args.probe}
    jobs = [flags + _scored_as(args) for flags in probes.values()]
    spawn = multiprocessing.get_context("spawn")  # fresh children: numba and the solver's threads start clean
    with concurrent.futures.ProcessPoolExecutor(max(1, args.jobs), mp_context=spawn) as pool:
        tallies = dict(zip(probes, map(tally, pool.map(score, jobs))))
    print(table(tallies))
    for name, t in tallies.items():
        for half in _bar.HALVES:
            if t[half]["lost"]:
                print(f"  {name}, half {half}: {'; '.join(t[half]['lost'])}")
    if args.json:
        args.json.write_text(json.dumps(tallies, indent=1))
    return 0


def _scored_as(args):
    """The flags of quality.py that score the cases and the variant ``args`` name."""
    flags = ["--laplacian", args.laplacian]
    flags += [x for value in args.set or () for x in ("--set", value)]
    flags += [x for value in args.patch or () for x in ("--patch", value)]
    return flags + (["--case", *args.case] if args.case else [])


if __name__ == "__main__":
    sys.exit(main())
