"""Quality benchmark: our transfer against three baselines and the authors' own weights.

For every case in ``../shared/cases/*`` (next to the repository; skipped with a
message when absent) and the sample stage ``sample_stages/character/character.usda``
(when present), every garment gets five sets of weights, each scored by stretch
p99 / p99.9, follow and weight error in the skeleton's test poses:

* ours (``usd_skin_transfer.transfer_weights``, with ``--set`` changes);
* closest point (Maya's Copy Skin Weights);
* the paper's plain method (its authors' sample);
* the anchored plain method: the plain method with every piece that has no
  match anchored by its 20 % points nearest the body (the simplest fix);
* the authors' (``truth.npz``).

Every baseline is cut to the number of influences ours writes (top K,
renormalised), as a DCC's influence limit would do before shipping.

The bar ours must clear, per garment, is issue 13's (``_bar.py``). Cases fall in two
halves: defaults are chosen on one and reported on the other, then the other way
round (docs/quality.md).

Usage::

    python benchmarks/quality.py [--json out.json] [--pictures DIR] [--case NAME ...]
                                 [--half A|B] [--set field=value ...]
                                 [--laplacian ours|robust-laplacian] [--subdivide N] [--coarsen F] [--inflate K]
                                 [--inflate-only NAME ...] [--flare K] [--flare-up K] [--inside-out]
                                 [--back-shell K] [--double-sided] [--hood K]
"""

import argparse
import json
import logging
import math
import sys
import time
from pathlib import Path

# Run from a checkout: the benchmark helpers and this repository's package come first.
sys.path[:0] = [str(Path(__file__).resolve().parent), str(Path(__file__).resolve().parents[1])]

import numpy as np  # noqa: E402

import _ablation  # noqa: E402
import _bar  # noqa: E402
import _cases  # noqa: E402
import _probes  # noqa: E402
from usd_skin_transfer import transfer_weights  # noqa: E402
from usd_skin_transfer.core import BodySurface  # noqa: E402
from usd_skin_transfer.quality import baselines, evaluation as ev  # noqa: E402
from usd_skin_transfer.quality.body_axes import body_frame  # noqa: E402
from usd_skin_transfer.quality.metrics import facing_the_body  # noqa: E402
from usd_skin_transfer.quality.poses import test_poses  # noqa: E402
from usd_skin_transfer.quality.reference_matching import reference_closest_point  # noqa: E402
from usd_skin_transfer.quality.skeleton_roles import find_roles  # noqa: E402

METHODS = ("ours", "closest", "plain", "anchored", "author")
METRICS = ("stretch_p99", "stretch_p999", "follow", "error", "error_reliable")
#: Every figure a row keeps: the printed ones, and the follow over the near points facing the body.
FIGURES = (*METRICS, "follow_facing")

log = logging.getLogger("quality")


def method_weights(case, garment, settings, body_surface, closest):
    """Weights of every method for one garment (None where one failed), and what ours did."""
    b = case.body
    weights, extra = {}, {}
    t0 = time.perf_counter()
    try:
        result = transfer_weights(None, None, None, garment.points, garment.faces, settings, body=body_surface)
        weights["ours"], K = result.weights, result.max_influences
        extra["ours_status"] = (result.matched, result.inpainted, result.fallback)
        extra["matched_fraction"] = float(np.mean(result.matched))
        extra["fallback_fraction"] = float(np.mean(result.fallback))
    except Exception as exc:  # noqa: BLE001 - a refusal is a result: it fails the bar
        extra["ours_failure"] = f"{type(exc).__name__}: {exc}"
        K = int(np.diff(b.weights.tocsr().indptr).max())
    extra["ours_seconds"] = time.perf_counter() - t0
    weights["closest"] = baselines.closest_point_weights(garment.points, b.points, b.faces, b.weights, closest)
    weights["plain"], info = baselines.plain_method_weights(garment.points, garment.faces,
                                                            b.points, b.faces, b.weights)
    extra["plain_failure"] = info["failure"]
    weights["anchored"], info = baselines.anchored_plain_weights(garment.points, garment.faces,
                                                                 b.points, b.faces, b.weights)
    extra["anchored_failure"] = info["failure"]
    for m in _bar.BASELINES:
        weights[m] = baselines.top_influences(weights[m], K)
    weights["author"] = case.truth.get(garment.path)
    return weights, extra


def garment_row(case, garment, poses, settings, body_surface):
    """Weights of every method for one garment, scored; a JSON-ready dict."""
    b = case.body
    truth = case.truth.get(garment.path)
    closest = reference_closest_point(b.points, b.faces, garment.points)  # one query for every method
    weights, extra = method_weights(case, garment, settings, body_surface, closest)
    facing = facing_the_body(garment.points, garment.faces, b.points, b.faces, closest=closest)
    quality = {m: ev.garment_quality(garment.points, garment.faces, weights.get(m), b.points,
                                     b.faces, b.weights, poses, truth=truth, facing=facing, closest=closest)
               for m in METHODS}
    row = {"case": case.name, "half": _bar.half_of(case.name), "garment": garment.path,
           "n_points": len(garment.points),
           "methods": {m: {k: quality[m][k] for k in FIGURES} for m in METHODS},
           "available": {m: weights.get(m) is not None for m in METHODS}}
    row.update({k: v for k, v in extra.items() if k != "ours_status"})
    row["verdict"] = {k: {"ok": ok, "value": v, "limit": lim} for k, (ok, v, lim) in _bar.verdict(quality).items()}
    if weights.get("ours") is None:
        row["verdict"]["refused"] = {"ok": False, "value": None, "limit": None}
    return row, weights, extra.get("ours_status")


def _fmt(x, width=8, digits=4):
    if x is None or math.isnan(x):
        return f"{'-':>{width}}"
    return f"{'inf':>{width}}" if math.isinf(x) else f"{x:{width}.{digits}f}"


def print_row(row):
    """Print the method lines and the verdict of one garment."""
    name = row["garment"].split("/")[-1]
    for k, m in enumerate(METHODS):
        lead = f"{row['case']:<24} {name:<28} {row['n_points']:>6}" if k == 0 else " " * 60
        q = row["methods"][m]
        if not row["available"][m]:
            why = {"ours": row.get("ours_failure", "unavailable"), "author": "no truth",
                   "plain": row.get("plain_failure") or "failed",
                   "anchored": row.get("anchored_failure") or "failed"}.get(m, "")
            print(f"{lead}  {m:<8} {why}")
            continue
        print(f"{lead}  {m:<8}" + "".join(_fmt(q[k]) for k in METRICS))
    parts = [f"{k} {'n/a' if v['ok'] is None else ('ok' if v['ok'] else 'FAIL')}"
             f" ({_fmt(v['value'], 0)} <= {_fmt(v['limit'], 0)})" for k, v in row["verdict"].items()
             if k != "refused"]
    refused = " REFUSED" if "refused" in row["verdict"] else ""
    print(" " * 60 + f"  bar{refused}: " + ", ".join(parts))


def _json_safe(x):
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _picture(directory, case, garment, weights, status, poses, axes):
    from usd_skin_transfer.quality.pictures import transfer_picture

    path = Path(directory) / f"{case.name}__{garment.path.strip('/').replace('/', '_')}.png"
    transfer_picture(path, f"{case.name} {garment.path}", garment.points, garment.faces, status,
                     weights["closest"], weights["ours"], poses, axes)


def run(args):
    """Score every garment of every selected case; returns the list of row dicts."""
    settings = _ablation.parse_settings(getattr(args, "set", None))
    rows = []
    header = f"{'case':<24} {'garment':<28} {'n':>6}  {'method':<8}" + "".join(
        f"{h:>8}" for h in ("p99", "p99.9", "follow", "error", "err.rel"))
    print(header + "\n" + "-" * len(header))
    for case in _cases.iter_cases():
        half = getattr(args, "half", None)
        if (args.case and case.name not in args.case) or half not in (None, _bar.half_of(case.name)):
            continue
        case = _probes.probed(case, args)
        sk = case.skeleton
        poses = test_poses(sk.joints, sk.parents, sk.bind, sk.up_axis)
        frame = body_frame(sk.bind[:, 3, :3], find_roles(sk.joints, sk.parents), sk.up_axis)
        axes = None if frame is None else (frame.left, frame.up, frame.front)
        surface = BodySurface(case.body.points, case.body.faces, case.body.weights)
        for garment in case.garments:
            row, weights, status = garment_row(case, garment, poses, settings, surface)
            rows.append(row)
            print_row(row)
            if args.pictures and weights.get("ours") is not None and poses:
                _picture(args.pictures, case, garment, weights, status, poses, axes)
    return rows


def print_summary(rows, seconds):
    """The verdict per half and the garments below the bar."""
    print(f"\n{sum(map(_bar.passes, rows))}/{len(rows)} garments clear the bar ({seconds:.1f} s)")
    for half, s in _bar.summary(rows).items():
        if s["garments"]:
            ratio = s["median_tear_ratio_to_author"]
            print(f"  half {half} ({_bar.HALVES[half]}): {s['pass']}/{s['garments']} clear the bar; median tearing "
                  f"ours / authors' {_fmt(ratio, 0, 3)} over {s['tear_ratio_garments']} garments; "
                  f"{s['lost_to_a_baseline']} below it that a baseline clears")
    for r in rows:
        if not _bar.passes(r):
            failed = [k for k, v in r["verdict"].items() if v["ok"] is False]
            if _bar.misses_follow_only_facing_away(r):
                failed[failed.index("follow")] = "follow (only where it faces away from the body)"
            baselines = _bar.cleared_by(r)
            cleared = f" (cleared by {', '.join(baselines)})" if baselines else ""
            print(f"  below the bar: {r['case']} {r['garment']}: {', '.join(failed)}{cleared}")


def parser():
    """The command line: what to score, the probes, and the ablations."""
    command = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    command.add_argument("--json", type=Path, help="also write every number to this JSON file")
    command.add_argument("--pictures", type=Path, help="write one PNG per garment into this folder")
    command.add_argument("--case", nargs="*", help="only these case names")
    command.add_argument("--half", choices=sorted(_bar.HALVES), help="only the cases of this half")
    _probes.add_arguments(command)
    _ablation.add_arguments(command)
    return command


def main(argv=None):
    args = parser().parse_args(argv)
    _ablation.apply_patches(args)
    logging.basicConfig(level=logging.WARNING)
    t0 = time.perf_counter()
    rows = run(args)
    print_summary(rows, time.perf_counter() - t0)
    if args.json:
        args.json.write_text(json.dumps(_json_safe({"rows": rows, "summary": _bar.summary(rows)}), indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
