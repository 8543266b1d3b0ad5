"""The three families benchmarks/tearing_frontier.py walks, on a hand-built strip.

The script itself runs on ../shared/cases; these check that each family's steps are
what its docstring says: rows still sum to one, the blend moves linearly, the sweeps
tear less, and the hot-spot step replaces exactly the hot points and their ring.
"""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from meshes import flat_grid
from usd_skin_transfer.quality.metrics import stretch
from usd_skin_transfer.quality.poses import Pose

pytest.importorskip("pxr")  # the script reads its cases with USD
BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def frontier():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        spec = importlib.util.spec_from_file_location("tearing_frontier", BENCHMARKS / "tearing_frontier.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(BENCHMARKS))


def _strip():
    """A 9 × 9 grid whose weights step from joint 0 to joint 1 across x = 0.5, and a pose
    moving joint 1 up, so only the edges across the step stretch."""
    V, F = flat_grid(9)
    step = (V[:, 0] > 0.5).astype(float)
    ours = sp.csr_matrix(np.column_stack([1 - step, step]))
    authors = sp.csr_matrix(np.column_stack([1 - V[:, 0], V[:, 0]]))
    moved = np.stack([np.eye(4), np.eye(4)])
    moved[1, 3, 2] = 0.3
    return V, F, ours, authors, [Pose("lift", moved)]


def _row_sums(W):
    return np.asarray(W.sum(axis=1)).ravel()


def test_the_steps_toward_the_authors_blend_linearly(frontier):
    V, F, ours, authors, _ = _strip()
    steps = list(frontier.toward_authors(ours, authors))
    assert [label.split("t = ")[1] for label, _ in steps] == ["0.1", "0.25", "0.5", "0.75"]
    for (_, W), t in zip(steps, frontier.TOWARD_AUTHORS):
        np.testing.assert_allclose(W.toarray(), (1 - t) * ours.toarray() + t * authors.toarray())


def test_sweeping_everywhere_keeps_rows_whole_and_tears_less_each_time(frontier):
    V, F, ours, _, poses = _strip()
    tearing = [stretch(V, F, ours, poses)["p999"]]
    for _, W in frontier.swept_everywhere(ours, F):
        np.testing.assert_allclose(_row_sums(W), 1.0)
        tearing.append(stretch(V, F, W, poses)["p999"])
    assert all(later < earlier for earlier, later in zip(tearing, tearing[1:]))


def test_the_hot_spot_step_replaces_the_hottest_edges_points_and_their_ring_only(frontier):
    V, F, ours, authors, poses = _strip()
    strained = stretch(V, F, ours, poses)
    hottest = strained["edges"][np.argsort(-strained["per_edge"])[0]]   # one edge: 0.2 % of 208
    label, W = next(frontier.authors_at_hot_spots(ours, authors, V, F, poses))
    changed = np.flatnonzero(abs(W - ours).sum(axis=1).A.ravel() > 0)
    replaced = np.flatnonzero(abs(W - authors).sum(axis=1).A.ravel() == 0)
    assert set(hottest) <= set(replaced)
    assert label.startswith("authors' rows on the worst 0.2 % of edges")
    np.testing.assert_allclose(_row_sums(W), 1.0)
    # Every point that changed took the authors' row whole, and lies within one edge of a hot one.
    assert len(changed) > len(hottest) and set(changed) <= set(replaced)
    ring = {int(j) for e in strained["edges"] if set(e) & set(hottest) for j in e}
    assert set(changed) <= ring
