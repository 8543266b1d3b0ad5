"""Quality benchmark: our transfer against closest point, the plain method and the author.

For every case in ``../shared/cases/*`` (next to the repository; skipped with a
message when absent) and the sample stage ``sample_stages/character/character.usda``
(when present), every garment gets four sets of weights — ours
(``usd_skin_transfer.transfer_weights``), the closest-point baseline, the
paper's plain method and the author's (``truth.npz``) — each scored by stretch
p99 / p99.9, follow and weight error in the skeleton's test poses.

The bar ours must clear, per garment:

* tearing:  p99.9 ≤ 1.10 × min(closest, plain)
* stretch:  p99   ≤ 1.10 × plain   (closest when plain failed or is non-finite)
* follow:   follow ≤ max(1.5 × closest, 0.005)
* error:    error ≤ closest + 0.02            (when the author's weights exist)

Stretch comparisons allow an absolute 1e-4 so float32 rounding on rigid
garments (all values ≈ 0) cannot fail the bar.

Usage::

    python benchmarks/quality.py [--json out.json] [--pictures DIR] [--case NAME ...]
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

import _cases  # noqa: E402
from usd_skin_transfer.quality import baselines, evaluation as ev  # noqa: E402
from usd_skin_transfer.quality.body_axes import body_frame  # noqa: E402
from usd_skin_transfer.quality.poses import test_poses  # noqa: E402
from usd_skin_transfer.quality.skeleton_roles import find_roles  # noqa: E402

METHODS = ("ours", "closest", "plain", "author")
METRICS = ("stretch_p99", "stretch_p999", "follow", "error", "error_reliable")
STRETCH_SLACK = 1e-4

log = logging.getLogger("quality")


def load_ours():
    """``(transfer_weights, BodySurface)`` or None when our transfer is not importable."""
    try:
        from usd_skin_transfer import transfer_weights
        from usd_skin_transfer.core.matching import BodySurface
    except Exception as exc:  # noqa: BLE001 - report and carry on with the baselines
        print(f"ours: unavailable ({type(exc).__name__}: {exc})")
        return None
    return transfer_weights, BodySurface


def _finite(x):
    return x is not None and math.isfinite(x)


def verdict(q):
    """The bar for ours given per-method quality dicts; dict of check -> (ok, value, limit)."""
    ours, closest, plain = q["ours"], q["closest"], q["plain"]
    tear_refs = [m["stretch_p999"] for m in (closest, plain) if _finite(m["stretch_p999"])]
    p99_ref = plain["stretch_p99"] if _finite(plain["stretch_p99"]) else closest["stretch_p99"]
    checks = {
        "tear": (ours["stretch_p999"], 1.10 * min(tear_refs) + STRETCH_SLACK if tear_refs else math.nan),
        "p99": (ours["stretch_p99"], 1.10 * p99_ref + STRETCH_SLACK),
        "follow": (ours["follow"], max(1.5 * closest["follow"], 0.005) if _finite(closest["follow"])
                   else 0.005),
    }
    if _finite(closest["error"]):
        checks["error"] = (ours["error"], closest["error"] + 0.02)
    out = {}
    for name, (value, limit) in checks.items():
        if name == "follow" and not _finite(value):
            out[name] = (None, value, limit)          # no garment point near the body: n/a
        else:
            out[name] = (bool(_finite(value) and _finite(limit) and value <= limit), value, limit)
    return out


def garment_row(case, garment, poses, ours, body_surface):
    """Weights of every method for one garment, scored; a JSON-ready dict."""
    b = case.body
    truth = case.truth.get(garment.path)
    weights, extra = {}, {}
    t0 = time.perf_counter()
    if ours is not None:
        try:
            result = ours[0](None, None, None, garment.points, garment.faces, body=body_surface)
            weights["ours"] = result.weights
            extra["ours_status"] = (result.matched, result.inpainted, result.fallback)
            extra["matched_fraction"] = float(np.mean(result.matched))
            extra["fallback_fraction"] = float(np.mean(result.fallback))
        except Exception as exc:  # noqa: BLE001 - one failing garment must not stop the table
            extra["ours_failure"] = f"{type(exc).__name__}: {exc}"
    extra["ours_seconds"] = time.perf_counter() - t0
    weights["closest"] = baselines.closest_point_weights(garment.points, b.points, b.faces, b.weights)
    weights["plain"], info = baselines.plain_method_weights(garment.points, garment.faces,
                                                     b.points, b.faces, b.weights)
    extra["plain_failure"] = info["failure"]
    weights["author"] = truth
    quality = {m: ev.garment_quality(garment.points, garment.faces, weights.get(m), b.points,
                                     b.faces, b.weights, poses, truth=truth) for m in METHODS}
    row = {"case": case.name, "garment": garment.path, "n_points": len(garment.points),
           "methods": {m: {k: quality[m][k] for k in METRICS} for m in METHODS},
           "available": {m: weights.get(m) is not None for m in METHODS}}
    row.update({k: v for k, v in extra.items() if k != "ours_status"})
    if weights.get("ours") is not None:
        row["verdict"] = {k: {"ok": ok, "value": v, "limit": lim} for k, (ok, v, lim) in verdict(quality).items()}
        if truth is not None:
            row["gap_to_author"] = {k: quality["ours"][k] - quality["author"][k]
                                    for k in ("stretch_p99", "stretch_p999", "follow")}
    return row, weights, extra.get("ours_status")


def _fmt(x, width=8, digits=4):
    if x is None or math.isnan(x):
        return f"{'-':>{width}}"
    return f"{'inf':>{width}}" if math.isinf(x) else f"{x:{width}.{digits}f}"


def print_row(row):
    """Print the four method lines, the verdict and the gap to the author of one garment."""
    name = row["garment"].split("/")[-1]
    for k, m in enumerate(METHODS):
        lead = f"{row['case']:<20} {name:<24} {row['n_points']:>6}" if k == 0 else " " * 52
        q = row["methods"][m]
        if not row["available"][m]:
            why = {"ours": row.get("ours_failure", "unavailable"),
                   "plain": row.get("plain_failure") or "failed", "author": "no truth"}.get(m, "")
            print(f"{lead}  {m:<8} {why}")
            continue
        print(f"{lead}  {m:<8}" + "".join(_fmt(q[k]) for k in METRICS))
    if "verdict" in row:
        parts = [f"{k} {'n/a' if v['ok'] is None else ('ok' if v['ok'] else 'FAIL')}"
                 f" ({_fmt(v['value'], 0)} <= {_fmt(v['limit'], 0)})" for k, v in row["verdict"].items()]
        print(" " * 52 + "  bar: " + ", ".join(parts))
    if "gap_to_author" in row:
        g = row["gap_to_author"]
        print(" " * 52 + "  ours - author: " + ", ".join(f"{k} {_fmt(v, 0)}" for k, v in g.items()))


def _passes(row):
    return "verdict" in row and all(v["ok"] is not False for v in row["verdict"].values())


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
    """Score every garment of every available case; returns the list of row dicts."""
    ours = load_ours()
    rows = []
    header = f"{'case':<20} {'garment':<24} {'n':>6}  {'method':<8}" + "".join(
        f"{h:>8}" for h in ("p99", "p99.9", "follow", "error", "err.rel"))
    print(header + "\n" + "-" * len(header))
    for case in _cases.iter_cases():
        if args.case and case.name not in args.case:
            continue
        sk = case.skeleton
        poses = test_poses(sk.joints, sk.parents, sk.bind, sk.up_axis)
        frame = body_frame(sk.bind[:, 3, :3], find_roles(sk.joints, sk.parents), sk.up_axis)
        axes = None if frame is None else (frame.left, frame.up, frame.front)
        surface = ours[1](case.body.points, case.body.faces, case.body.weights) if ours else None
        for garment in case.garments:
            row, weights, status = garment_row(case, garment, poses, ours, surface)
            rows.append(row)
            print_row(row)
            if args.pictures and weights.get("ours") is not None and poses:
                _picture(args.pictures, case, garment, weights, status, poses, axes)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, help="also write every number to this JSON file")
    parser.add_argument("--pictures", type=Path, help="write one PNG per garment into this folder")
    parser.add_argument("--case", nargs="*", help="only these case names")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    t0 = time.perf_counter()
    rows = run(args)
    judged = [r for r in rows if "verdict" in r]
    print(f"\n{sum(map(_passes, judged))}/{len(judged)} garments clear the bar "
          f"({len(rows)} garments, {time.perf_counter() - t0:.1f} s)")
    for r in judged:
        if not _passes(r):
            failed = [k for k, v in r["verdict"].items() if v["ok"] is False]
            print(f"  below the bar: {r['case']} {r['garment']}: {', '.join(failed)}")
    if args.json:
        args.json.write_text(json.dumps(_json_safe(rows), indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
