"""The bar under twelve probes at once: how the defaults hold on characters nobody tuned for.

Each probe changes every garment of every case the way another character might
(``_probes.py``): denser, coarser (an LOD with half the faces), looser, flared at
the hem or at the top, a looser shoe, sunk into a fuller body; or, for the garment the
cases lack, a hood cut from each body (4 and 8 × its D off the crown). For each, per
half, the table gives the garments that clear issue 13's checks on characters we do not have (tearing, p99, follow; no
garment refused), and in brackets the misses a baseline clears with the same
limits: the real losses (``_bar.cleared_by``). Two more rows count the follow
misses, and those only at near points that face away from the body
(``_bar.misses_follow_only_facing_away``). ``--set`` and ``--patch`` score a
variant the same way, so two tables compare a change over every probe.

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
    "LOD 0.5": ["--coarsen", "0.5"],
    "flare 1": ["--flare", "1"],
    "flare 2": ["--flare", "2"],
    "inflate 0.5": ["--inflate", "0.5"],
    "shoes 1": ["--inflate", "1", "--inflate-only", "Footwear", "Feet"],
    "flare-up 1": ["--flare-up", "1"],
    "sink 0.5": ["--inflate=-0.5"],
    "sink 1": ["--inflate=-1"],
    "hood 4": ["--hood", "4"],
    "hood 8": ["--hood", "8"],
}


def score(argv):
    """quality.py's rows for one probe (its flags ``argv``), its printing swallowed."""
    args = quality.parser().parse_args(argv)
    _ablation.apply_patches(args)
    with contextlib.redirect_stdout(io.StringIO()):
        return quality.run(args)


def tally(rows):
    """Per half: garments, those clearing the unseen checks, the misses a baseline clears (names),
    the follow misses, and those only where the garment faces away from the body."""
    out = {h: {"garments": 0, "clear": 0, "lost": [], "follow_misses": 0, "facing_away": 0} for h in _bar.HALVES}
    for row in map(_bar.on_unseen_checks, rows):
        half = out[row["half"]]
        half["garments"] += 1
        half["follow_misses"] += row["verdict"].get("follow", {}).get("ok") is False
        half["facing_away"] += _bar.misses_follow_only_facing_away(row)
        if _bar.passes(row):
            half["clear"] += 1
        elif baselines := _bar.cleared_by(row):
            half["lost"].append(f"{row['garment'].rsplit('/', 1)[-1]} ({', '.join(baselines)})")
    return out


#: The table's rows: a label, and each half's figure of a tally.
ROWS = {
    "clear (lost to a baseline)": lambda t: (t["clear"], len(t["lost"])),
    "follow misses": lambda t: (t["follow_misses"],),
    "of them only facing away": lambda t: (t["facing_away"],),
}


def table(tallies):
    """Markdown: a column a probe, then the totals; cells ``A·B``, the first row ``A·B (lost A·lost B)``."""
    total = {h: {key: sum(t[h][key] for t in tallies.values()) for key in ("clear", "follow_misses", "facing_away")}
             | {"lost": [x for t in tallies.values() for x in t[h]["lost"]]} for h in _bar.HALVES}
    def cell(t, figures):
        (a, *lost_a), (b, *lost_b) = figures(t["A"]), figures(t["B"])
        return f"{a}·{b}" + (f" ({lost_a[0]}·{lost_b[0]})" if lost_a else "")
    lines = ["| | " + " | ".join([*tallies, "all"]) + " |", "|---" * (len(tallies) + 2) + "|"]
    for label, figures in ROWS.items():
        lines.append(f"| {label} | " + " | ".join(cell(t, figures) for t in [*tallies.values(), total]) + " |")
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
