"""How far the tearing can fall before the follow check fails, per garment (issue 13's goal).

Issue 13 asks for a median tearing of at most the authors' on both halves, and the bar
asks every garment to follow the body within max(1.5 × closest point's follow, 0.005).
The authors' own weights on half B follow six times worse than that limit. This script
measures whether the two can hold at once: for each garment where tearing matters it
walks ours along three families of weights that tear less, and prints for each step
the tearing against the authors' and the follow against its limit.

* **toward the authors** — ``(1 − t) · ours + t · authors'`` (an oracle: it reads the
  authors' weights);
* **swept everywhere** — ours after n Jacobi sweeps of strength 0.5 over every point,
  contact included (what ours leaves out to keep the garment on the body);
* **authors' rows at the hot spots** — the authors' rows on the points, and one ring
  around them, of the fraction of edges that tear most under the test poses (an oracle:
  it reads the poses and the authors' weights; the follow is a 95th percentile, so a
  few points may leave the body unseen).

The last lines give, per half, the median over garments of the lowest ratio any step
reaches while the garment still follows within its limit. Where that median stays
above 1.0, no step of any family reaches the goal without failing the bar.

Usage::

    python benchmarks/tearing_frontier.py                 # every case with authors' weights
    python benchmarks/tearing_frontier.py --half B
"""

import argparse
import logging
import statistics
import sys
from pathlib import Path

sys.path[:0] = [str(Path(__file__).resolve().parent), str(Path(__file__).resolve().parents[1])]

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

import _bar  # noqa: E402
import _cases  # noqa: E402
from quality import method_weights  # noqa: E402
from usd_skin_transfer import TransferSettings  # noqa: E402
from usd_skin_transfer.core import BodySurface  # noqa: E402
from usd_skin_transfer.core.smoothing import smooth  # noqa: E402
from usd_skin_transfer.quality.evaluation import garment_quality  # noqa: E402
from usd_skin_transfer.quality.metrics import facing_the_body, stretch  # noqa: E402
from usd_skin_transfer.quality.poses import test_poses  # noqa: E402
from usd_skin_transfer.quality.reference_matching import reference_closest_point  # noqa: E402

TOWARD_AUTHORS = (0.1, 0.25, 0.5, 0.75)
SWEEPS, SWEEP_STRENGTH = (2, 5, 10, 20, 50), 0.5
HOT_FRACTIONS = (0.002, 0.005, 0.01, 0.02)


def toward_authors(ours, authors):
    """Steps ``(label, (n,J) csr)`` from ours toward the authors' weights."""
    for t in TOWARD_AUTHORS:
        yield f"toward the authors, t = {t:g}", (1 - t) * ours + t * authors


def swept_everywhere(ours, faces):
    """Steps ``(label, (n,J) csr)``: ours swept over every point, contact included."""
    everywhere = np.ones(ours.shape[0], bool)
    for steps in SWEEPS:
        yield f"swept everywhere, {steps} × {SWEEP_STRENGTH:g}", smooth(ours, faces, everywhere, steps, SWEEP_STRENGTH)


def authors_at_hot_spots(ours, authors, points, faces, poses):
    """Steps ``(label, (n,J) csr)``: the authors' rows where ours tears most, one ring wide."""
    n = ours.shape[0]
    strained = stretch(points, faces, ours, poses)
    per_edge, edges = strained["per_edge"], strained["edges"]
    ring = sp.coo_matrix((np.ones(2 * len(edges)), (edges.ravel(), edges[:, ::-1].ravel())), shape=(n, n)).tocsr()
    for fraction in HOT_FRACTIONS:
        hot = np.zeros(n, bool)
        hot[edges[np.argsort(-per_edge)[:max(1, int(fraction * len(edges)))]].ravel()] = True
        hot |= ring @ hot > 0
        keep = sp.diags((~hot).astype(float))
        yield (f"authors' rows on the worst {100 * fraction:g} % of edges ({100 * hot.mean():.1f} % of points)",
               keep @ ours + (sp.identity(n) - keep) @ authors)


def garment_frontier(case, garment, poses, surface):
    """Print one garment's steps; returns the lowest ratio that keeps the follow, or None."""
    b = case.body
    closest = reference_closest_point(b.points, b.faces, garment.points)
    weights, _ = method_weights(case, garment, TransferSettings(), surface, closest)
    facing = facing_the_body(garment.points, garment.faces, b.points, b.faces, closest=closest)

    def score(W):
        return garment_quality(garment.points, garment.faces, W, b.points, b.faces, b.weights, poses,
                               facing=facing, closest=closest)

    authors, closest_q = score(weights["author"]), score(weights["closest"])
    if weights.get("ours") is None or not closest_q["stretch_p999"] > _bar.TEARING_MATTERS:
        return None
    limit = _bar.follow_limit(closest_q["follow"])
    print(f"\n{case.name} {garment.path}: the authors tear {authors['stretch_p999']:.3f} and follow "
          f"{authors['follow']:.4f}; the follow limit is {limit:.4f}")
    ours, truth = sp.csr_matrix(weights["ours"]), sp.csr_matrix(weights["author"])
    steps = [("ours", ours), *toward_authors(ours, truth), *swept_everywhere(ours, garment.faces),
             *authors_at_hot_spots(ours, truth, garment.points, garment.faces, poses)]
    best = None
    for label, W in steps:
        q = score(W)
        ratio = q["stretch_p999"] / authors["stretch_p999"]
        keeps = not q["follow"] > limit     # NaN: no point lies near enough to follow anything
        print(f"  {label:<58} tearing / authors' {ratio:6.3f}   follow {q['follow']:.4f}"
              f"{'' if keeps else '  (fails the follow)'}")
        if keeps and (best is None or ratio < best):
            best = ratio
    print(f"  lowest tearing / authors' that still follows: {best:.3f}" if best is not None
          else "  no step follows within the limit")
    return best


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--half", choices=sorted(_bar.HALVES))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    best = {half: [] for half in _bar.HALVES}
    for case in _cases.iter_cases():
        half = _bar.half_of(case.name)
        if not case.truth or args.half not in (None, half):
            continue
        sk = case.skeleton
        poses = test_poses(sk.joints, sk.parents, sk.bind, sk.up_axis)
        surface = BodySurface(case.body.points, case.body.faces, case.body.weights)
        for garment in case.garments:
            if case.truth.get(garment.path) is None:
                continue
            ratio = garment_frontier(case, garment, poses, surface)
            if ratio is not None:
                best[half].append(ratio)
    print()
    for half, ratios in best.items():
        if ratios:
            print(f"half {half} ({_bar.HALVES[half]}): median over {len(ratios)} garments of the lowest tearing "
                  f"/ authors' that still follows: {statistics.median(ratios):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
