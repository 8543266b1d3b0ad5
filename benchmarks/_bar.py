"""The bar of issue 13, per garment, and what it says per half (benchmarks/quality.py).

The bar ours must clear (the slack makes a difference of a percent or two of
stretch, which is invisible, no failure):

* tearing:  p99.9 ≤ 1.1 × the best baseline + 0.02
* stretch:  p99   ≤ 1.1 × the better plain method + 0.01  (closest point when both fail)
* follow:   follow ≤ max(1.5 × closest point's, 0.005)
* error:    error ≤ closest point's + 0.02  (when the authors' weights exist)

and no garment may be refused.

The limits come from the baselines' figures; a garment below the bar that a
baseline clears with the same limits is one a simple method gets right and ours
does not: a real loss, where one that no baseline clears (closest point tears,
the plain methods come out rigid and leave the body) may ask the impossible.
A follow miss only at the near points that face away from the body
(:func:`misses_follow_only_facing_away`) is such a one: across a gap, the nearest
body surface is another part (the torso under a sleeve, the other leg), and
following it is what makes closest point tear.
"""

import math
import statistics

BASELINES = ("closest", "plain", "anchored")
TEAR_SLACK, P99_SLACK = 0.02, 0.01
#: Closest point's p99.9 above which a garment counts as one where tearing matters.
TEARING_MATTERS = 0.05
#: The two halves: Ready Player Me characters, and the rest (Quaternius and the sample).
HALVES = {"A": "Ready Player Me", "B": "Quaternius + sample"}
#: The checks issue 13 makes on characters we do not have (the error needs the authors' weights).
UNSEEN_CHECKS = ("tear", "p99", "follow", "refused")
#: The figure of each method that each check of the bar reads.
CHECKED_FIGURE = {"tear": "stretch_p999", "p99": "stretch_p99", "follow": "follow", "error": "error"}


def half_of(case_name):
    """``"A"`` for the Ready Player Me cases, ``"B"`` for every other one."""
    return "A" if case_name.startswith("rpm_") else "B"


def _finite(x):
    return x is not None and math.isfinite(x)


def follow_limit(closest_follow):
    """The follow check's limit from closest point's follow: max(1.5 × it, 0.005)."""
    return max(1.5 * closest_follow, 0.005) if _finite(closest_follow) else 0.005


def verdict(q):
    """The bar for ours given per-method quality dicts; dict of check -> (ok, value, limit)."""
    ours, closest = q["ours"], q["closest"]
    tear_refs = [q[m]["stretch_p999"] for m in BASELINES if _finite(q[m]["stretch_p999"])]
    plains = [q[m]["stretch_p99"] for m in ("plain", "anchored") if _finite(q[m]["stretch_p99"])]
    p99_ref = min(plains) if plains else closest["stretch_p99"]
    limits = {
        "tear": 1.1 * min(tear_refs) + TEAR_SLACK if tear_refs else math.nan,
        "p99": 1.1 * p99_ref + P99_SLACK,
        "follow": follow_limit(closest["follow"]),
    }
    if _finite(closest["error"]):
        limits["error"] = closest["error"] + 0.02
    out = {}
    for name, limit in limits.items():
        value = ours[CHECKED_FIGURE[name]]
        if name == "follow" and not _finite(value):
            out[name] = (None, value, limit)          # no garment point near the body: n/a
        else:
            out[name] = (bool(_finite(value) and _finite(limit) and value <= limit), value, limit)
    return out


def passes(row):
    """Whether a garment's row clears every check of the bar."""
    return all(v["ok"] is not False for v in row["verdict"].values())


def on_unseen_checks(row):
    """The row judged only by :data:`UNSEEN_CHECKS` (a new dict; the row is not changed)."""
    return {**row, "verdict": {k: v for k, v in row["verdict"].items() if k in UNSEEN_CHECKS}}


def cleared_by(row):
    """The baselines whose own figures meet every limit ours is held to, (k,) list of names.

    A check ours cannot be scored on (no point near the body for follow) is skipped
    for them too; a baseline that failed (NaN figures) clears nothing.
    """
    q, checks = row["methods"], row["verdict"]
    def clears(method):
        figures = q[method]
        for check, v in checks.items():
            if check not in CHECKED_FIGURE or v["ok"] is None:
                continue
            x = figures.get(CHECKED_FIGURE[check])
            if not (_finite(x) and _finite(v["limit"]) and x <= v["limit"]):
                return False
        return True
    return [m for m in BASELINES if clears(m)]


def misses_follow_only_facing_away(row):
    """Whether ours misses the follow check, yet meets it over the near points that face the body.

    Meets it: ``follow_facing`` (quality.py's follow over the near points within the
    paper's θ of the body's normal) is within :func:`follow_limit` of closest point's
    own ``follow_facing``, or no near point faces the body at all (NaN). False for a
    row without the figure.
    """
    check = row["verdict"].get("follow")
    q = row["methods"]
    if not check or check["ok"] is not False or "follow_facing" not in q["ours"]:
        return False
    ours = q["ours"]["follow_facing"]
    return not _finite(ours) or ours <= follow_limit(q["closest"].get("follow_facing"))


def tear_ratio_to_author(row):
    """Our p99.9 over the authors', where tearing matters and both exist; else None."""
    q = row["methods"]
    if not (_finite(q["closest"]["stretch_p999"]) and q["closest"]["stretch_p999"] > TEARING_MATTERS):
        return None
    ours, author = q["ours"]["stretch_p999"], q["author"]["stretch_p999"]
    return ours / author if _finite(ours) and _finite(author) and author > 0 else None


def summary(rows):
    """Per half: garments clearing the bar, those below it a baseline clears, the median tearing ratio."""
    out = {}
    for half in HALVES:
        mine = [r for r in rows if r["half"] == half]
        ratios = [x for x in map(tear_ratio_to_author, mine) if x is not None]
        out[half] = {"garments": len(mine), "pass": sum(map(passes, mine)),
                     "lost_to_a_baseline": sum(1 for r in mine if not passes(r) and cleared_by(r)),
                     "median_tear_ratio_to_author": statistics.median(ratios) if ratios else None,
                     "tear_ratio_garments": len(ratios)}
    return out

