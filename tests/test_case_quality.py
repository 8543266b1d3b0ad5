"""The quality bar of benchmarks/quality.py holds on every garment of the real cases.

The cases live in ../shared/cases (skipped when absent); the sample character is
scored with them. This is the regression guard for the bar, not its measurement:
benchmarks/quality.py prints the numbers.
"""

import argparse
import contextlib
import dataclasses
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@contextlib.contextmanager
def _benchmarks_importable():
    """benchmarks/ on sys.path for the duration (its helpers import each other by name)."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        yield
    finally:
        sys.path.remove(str(BENCHMARKS))


def _quality_module():
    with _benchmarks_importable():
        spec = importlib.util.spec_from_file_location("quality_benchmark", BENCHMARKS / "quality.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module


def _bar_module():
    with _benchmarks_importable():
        import _bar
    return _bar


@pytest.fixture(scope="module")
def rows(shared_cases):
    quality = _quality_module()
    return quality, quality.run(argparse.Namespace(case=None, pictures=None, half=None, set=None))


def _failing(rows):
    _, judged = rows
    assert len(judged) >= 33
    return {f"{r['case']} {r['garment']}": [k for k, v in r["verdict"].items() if v["ok"] is False]
            for r in judged if not _bar_module().passes(r)}


def test_every_case_garment_clears_the_bar(rows):
    assert _failing(rows) == {}


def test_the_knights_trousers_with_their_closed_knee_pads_clear_p99(rows):
    # Issue 13's last miss: the pads were turned inside out, then their inner sides,
    # standing off the bent knee, copied it as inner layers.
    _, judged = rows
    legs, = [r for r in judged if r["garment"].endswith("Female_Knight_Legs")]
    assert legs["verdict"]["p99"]["ok"] is True


def test_the_layered_dress_follows_the_body_and_beats_its_authors_there(rows):
    _, judged = rows
    dress, = [r for r in judged if r["case"] == "rpm_dress_heels" and r["garment"].endswith("Outfit_Top")]
    ours, author = dress["methods"]["ours"], dress["methods"]["author"]
    assert ours["follow"] <= 0.005 < author["follow"]
    assert ours["stretch_p999"] < author["stretch_p999"]


def _sample_and_probes():
    """The bundled sample character as a benchmark case, and the probes module."""
    with _benchmarks_importable():
        import _cases
        import _probes
    return _cases.load_stage(_cases.SAMPLE_STAGE, name="sample_character"), _probes


def test_the_looser_fit_probe_can_move_only_the_named_garments():
    case, probes = _sample_and_probes()
    looser = probes.inflated(case, 0.5, only=["Collar"])
    moved = {g.path: not np.array_equal(g.points, h.points) for g, h in zip(case.garments, looser.garments)}
    assert moved == {g.path: g.path.endswith("/Collar") for g in case.garments}
    collar, = [(g, h) for g, h in zip(case.garments, looser.garments) if g.path.endswith("/Collar")]
    step = np.linalg.norm(collar[1].points - collar[0].points, axis=1)
    D = 0.05 * np.linalg.norm(np.ptp(collar[0].points, axis=0))
    assert np.allclose(step[step > 0], 0.5 * D)


def test_a_negative_looser_fit_sinks_the_garment_into_the_body():
    # A fuller body, or a garment modelled partly inside it (the Quaternius cases).
    import igl
    case, probes = _sample_and_probes()
    sunk = probes.inflated(case, -0.5)
    V, F = case.body.points, case.body.faces.astype(np.int64)

    def signed_distance(points):  # negative inside the body
        inside = igl.winding_number(V, F, points) > 0.5
        return np.sqrt(igl.point_mesh_squared_distance(points, V, F)[0]) * np.where(inside, -1.0, 1.0)
    for before, after in zip(case.garments, sunk.garments):
        D = 0.05 * np.linalg.norm(np.ptp(before.points, axis=0))
        step = np.linalg.norm(after.points - before.points, axis=1)
        assert np.allclose(step, 0.5 * D), before.path
        assert np.median(signed_distance(after.points) - signed_distance(before.points)) < -0.25 * D, before.path


@pytest.mark.parametrize("upwards", [False, True])
def test_the_flared_fit_probe_moves_each_garment_more_the_farther_its_points_from_its_fixed_end(upwards):
    case, probes = _sample_and_probes()
    flared = probes.flared(case, 2.0, upwards=upwards)
    up = "XYZ".index(case.skeleton.up_axis)
    for before, after in zip(case.garments, flared.garments):
        step = np.linalg.norm(after.points - before.points, axis=1)
        D = 0.05 * np.linalg.norm(np.ptp(before.points, axis=0))
        height = before.points[:, up]
        share = ((height - height.min()) if upwards else (height.max() - height)) / np.ptp(height)
        assert np.allclose(step, 2.0 * D * share), before.path
    assert probes.flared(case, 0.0) is case
    only = probes.flared(case, 2.0, only=["Collar"], upwards=upwards)
    assert [g is h for g, h in zip(case.garments, only.garments)] == ["Collar" not in g.path for g in case.garments]


def test_the_lod_probe_simplifies_every_garment_on_its_surface_and_carries_the_authors_weights():
    import igl
    case, probes = _sample_and_probes()
    rng = np.random.default_rng(0)
    case.truth = {g.path: rng.dirichlet(np.ones(3), len(g.points)) for g in case.garments}
    coarse = probes.coarsened(case, 0.5)
    for before, after in zip(case.garments, coarse.garments):
        assert 0.4 * len(before.faces) <= len(after.faces) <= 0.6 * len(before.faces), before.path
        assert np.array_equal(np.unique(after.faces), np.arange(len(after.points)))  # no stray points
        D = 0.05 * np.linalg.norm(np.ptp(before.points, axis=0))
        sq, _, _ = igl.point_mesh_squared_distance(after.points, before.points, before.faces.astype(np.int64))
        assert np.sqrt(sq).max() < 0.25 * D, before.path  # the same surface, only coarser
        W = coarse.truth[before.path]
        assert W.shape == (len(after.points), 3) and np.allclose(W.sum(axis=1), 1.0) and W.min() >= 0
    kept = np.isin(coarse.garments[0].points, case.garments[0].points).all(axis=1)
    if kept.any():  # a point the simplification did not move keeps its weights
        i = np.flatnonzero(kept)[0]
        j = np.flatnonzero((case.garments[0].points == coarse.garments[0].points[i]).all(axis=1))[0]
        assert np.allclose(coarse.truth[case.garments[0].path][i], case.truth[case.garments[0].path][j])
    assert probes.coarsened(case, 1.0) is case
    with _benchmarks_importable():
        import _cases
    one = dataclasses.replace(case, garments=[_cases.Mesh("/one", np.eye(3), np.array([[0, 1, 2]]))])
    assert probes.coarsened(one, 0.5).garments == one.garments  # a single triangle is kept, not emptied


def test_the_hood_probe_cuts_one_open_piece_from_the_head_and_stands_it_off_the_crown():
    case, probes = _sample_and_probes()
    with _benchmarks_importable():
        import _hoods
    from usd_skin_transfer.core import BodySurface, cleanup
    from usd_skin_transfer.quality.skeleton_roles import find_roles

    hooded = probes.probed(case, argparse.Namespace(hood=4.0))
    hood, = hooded.garments
    assert hooded.truth == {} and hood.path.endswith("/Hood")
    assert cleanup.vertex_components(hood.faces, len(hood.points))[1] == 1
    assert np.array_equal(np.unique(hood.faces), np.arange(len(hood.points)))
    body = BodySurface(case.body.points, case.body.faces, case.body.weights)
    off = np.sqrt(body.closest_points(hood.points)[0])
    under = case.body.points[np.unique(_hoods.hood_faces(case))]  # the body the hood was cut from
    D = 0.05 * np.linalg.norm(np.ptp(under, axis=0))
    looser = np.sqrt(body.closest_points(_hoods.hood(case, 8.0).points)[0])
    assert off.min() < 0.3 * D and off.max() <= 4.0 * D + 1e-9 < looser.max()  # tight at the rim, loose at the crown
    assert len(under) == len(hood.points) and np.linalg.norm(hood.points - under, axis=1).max() <= 4.0 * D + 1e-9
    sk = case.skeleton
    head = sk.bind[find_roles(sk.joints, sk.parents)["head"], 3, :3]
    assert np.linalg.norm(hood.points.mean(axis=0) - head) < 0.15 * np.ptp(case.body.points[:, 1])
    assert _hoods.hooded(case, 0.0) is case


def test_the_inside_out_probe_winds_every_face_the_other_way():
    case, probes = _sample_and_probes()
    for before, after in zip(case.garments, probes.inside_out(case).garments):
        assert np.array_equal(after.points, before.points)
        assert np.array_equal(after.faces, before.faces[:, ::-1])


def test_the_back_shell_probe_gives_every_garment_its_surface_again_behind_it_wound_the_other_way():
    case, probes = _sample_and_probes()
    case.truth = {g.path: np.full((len(g.points), 2), 0.5) for g in case.garments}
    shelled = probes.back_shelled(case, 0.5)
    for before, after in zip(case.garments, shelled.garments):
        n = len(before.points)
        assert np.array_equal(after.points[:n], before.points)
        step = np.linalg.norm(after.points[n:] - before.points, axis=1)
        D = 0.05 * np.linalg.norm(np.ptp(before.points, axis=0))
        assert np.allclose(step[step > 0], 0.5 * D)
        assert np.array_equal(after.faces, np.vstack([before.faces, before.faces[:, ::-1] + n]))
        assert shelled.truth[before.path].shape == (2 * n, 2)
    assert probes.back_shelled(case, 0.0) is case


def test_shoes_standing_half_a_D_off_the_feet_clear_the_bar(shared_cases):
    # Change 11 of issue 13: the pull reaches them beyond D. Before it the dress heels and
    # the sweater's boots missed on error against closest point.
    quality = _quality_module()
    judged = quality.run(argparse.Namespace(case=None, pictures=None, half=None, set=None, inflate=0.5,
                                            inflate_only=["Footwear", "Feet"]))
    shoes = [r for r in judged if r["garment"].endswith(("Footwear", "Feet"))]
    assert len(shoes) >= 7
    assert [r["garment"] for r in shoes if not _bar_module().passes(r)] == []


def _figures(p99, p999, follow, error=float("nan")):
    return {"stretch_p99": p99, "stretch_p999": p999, "follow": follow, "error": error, "error_reliable": error}


def _row(**methods):
    # Rows as benchmarks/quality.py builds them: a method that failed or is absent has NaN figures.
    bar = _bar_module()
    nan = float("nan")
    q = {m: methods.get(m) or _figures(nan, nan, nan) for m in ("ours", *bar.BASELINES, "author")}
    verdict = {k: {"ok": ok, "value": v, "limit": lim} for k, (ok, v, lim) in bar.verdict(q).items()}
    return {"methods": q, "verdict": verdict}


def test_a_follow_miss_only_where_the_garment_faces_away_from_the_body_is_told_apart():
    bar = _bar_module()
    def row(ours_facing, closest_facing):
        r = _row(ours=_figures(0.2, 0.4, 0.020), closest=_figures(0.5, 1.0, 0.001), plain=_figures(0.2, 0.4, 0.030))
        r["methods"]["ours"]["follow_facing"], r["methods"]["closest"]["follow_facing"] = ours_facing, closest_facing
        return r
    assert bar.misses_follow_only_facing_away(row(0.004, 0.001))
    assert bar.misses_follow_only_facing_away(row(None, None))          # no near point faces the body
    assert not bar.misses_follow_only_facing_away(row(0.020, 0.001))    # it misses where it faces the body too
    no_figure = _row(ours=_figures(0.2, 0.4, 0.020), closest=_figures(0.5, 1.0, 0.001))
    assert not bar.misses_follow_only_facing_away(no_figure)
    followed = _row(ours=_figures(0.2, 0.4, 0.001), closest=_figures(0.5, 1.0, 0.001))
    followed["methods"]["ours"]["follow_facing"] = 0.5
    assert not bar.misses_follow_only_facing_away(followed)           # no follow miss to explain


def test_the_bar_is_held_against_the_best_baseline_with_its_slack():
    bar = _bar_module()
    row = _row(ours=_figures(0.27, 0.55, 0.004), closest=_figures(0.50, 1.00, 0.002), plain=_figures(0.25, 0.50, 0.010))
    limits = {k: round(v["limit"], 6) for k, v in row["verdict"].items()}
    assert limits == {"tear": round(1.1 * 0.50 + 0.02, 6), "p99": round(1.1 * 0.25 + 0.01, 6), "follow": 0.005}
    assert bar.passes(row)


def test_a_garment_below_the_bar_names_the_baselines_that_clear_it():
    # Ours tears; the plain method meets every limit ours is held to; closest point tears more.
    bar = _bar_module()
    row = _row(ours=_figures(0.27, 0.80, 0.004), closest=_figures(0.50, 1.00, 0.002), plain=_figures(0.25, 0.50, 0.004))
    assert not bar.passes(row)
    assert bar.cleared_by(row) == ["plain"]
    assert bar.summary([{**row, "half": "B"}])["B"]["lost_to_a_baseline"] == 1


def test_no_baseline_clears_a_bar_that_asks_the_impossible():
    # Closest point tears; the rigid plain method leaves the body (follow), so its near-zero
    # stretch sets limits nobody meets: a miss, but not one a simple method gets right.
    bar = _bar_module()
    row = _row(ours=_figures(0.10, 0.20, 0.002), closest=_figures(0.60, 1.30, 0.0002),
               plain=_figures(0.005, 0.01, 0.07))
    assert not bar.passes(row)
    assert bar.cleared_by(row) == []
    assert bar.summary([{**row, "half": "B"}])["B"]["lost_to_a_baseline"] == 0


def test_follow_not_scored_for_ours_is_not_asked_of_the_baselines():
    bar = _bar_module()
    row = _row(ours=_figures(0.10, 0.90, float("nan")), closest=_figures(0.50, 0.70, float("nan")))
    assert row["verdict"]["follow"]["ok"] is None
    assert bar.cleared_by(row) == ["closest"]


def test_the_unseen_checks_leave_out_only_the_error():
    # Issue 13 checks tearing, p99 and follow on characters we do not have; the error needs the authors.
    bar = _bar_module()
    row = _row(ours=_figures(0.27, 0.55, 0.004, error=0.5), closest=_figures(0.50, 1.00, 0.002, error=0.1),
               plain=_figures(0.25, 0.50, 0.004))
    assert not bar.passes(row) and row["verdict"]["error"]["ok"] is False
    assert bar.passes(bar.on_unseen_checks(row))
    assert row["verdict"]["error"]["ok"] is False  # the row itself is left as it was
    far = _row(ours=_figures(0.27, 0.55, 0.009), closest=_figures(0.50, 1.00, 0.002), plain=_figures(0.25, 0.50, 0.004))
    assert not bar.passes(bar.on_unseen_checks(far)) and bar.cleared_by(bar.on_unseen_checks(far)) == ["plain"]


def test_the_probe_table_tallies_what_quality_scores_under_each_probe(tmp_path, capsys):
    with _benchmarks_importable():
        import probe_table
        import quality
        out = tmp_path / "tallies.json"
        assert probe_table.main(["--case", "sample_character", "--probe", "sink 0.5", "--probe", "as they are",
                                 "--jobs", "1", "--json", str(out)]) == 0
        rows = quality.run(quality.parser().parse_args(["--case", "sample_character", "--inflate=-0.5"]))
    tallies = json.loads(out.read_text())
    assert list(tallies) == ["as they are", "sink 0.5"]  # the table's order, not the command line's
    assert tallies["sink 0.5"] == probe_table.tally(rows)
    assert tallies["sink 0.5"]["B"]["garments"] == 5 and tallies["sink 0.5"]["A"]["garments"] == 0
    printed = capsys.readouterr().out
    assert "| | as they are | sink 0.5 | all |" in printed and "| of them only facing away |" in printed


def test_copies_of_a_point_rounded_apart_are_one_point(shared_cases):
    """The dress case's hair with every face on points of its own, each copy one float32
    ulp off (an exporter's rounding): welded, the faces do not part when posed."""
    from usd_skin_transfer import transfer_weights
    from usd_skin_transfer.core import BodySurface

    with _benchmarks_importable():
        import _cases
    case = _cases.load_stage(shared_cases / "rpm_dress_heels" / "stage.usda")
    hair = next(g for g in case.garments if g.path.endswith("Hair"))
    body = BodySurface(case.body.points, case.body.faces, case.body.weights)
    corners = hair.points[hair.faces.ravel()].astype(np.float32)
    away = np.where(np.random.default_rng(0).random(corners.shape) < 0.5, -np.inf, np.inf)
    apart = np.nextafter(corners, away.astype(np.float32)).astype(np.float64)
    welded = transfer_weights(None, None, None, hair.points, hair.faces, body=body).weights
    split = transfer_weights(None, None, None, apart, np.arange(len(apart)).reshape(-1, 3), body=body).weights
    dense = [w.toarray() if hasattr(w, "toarray") else np.asarray(w) for w in (welded, split)]
    assert np.abs(dense[1] - dense[0][hair.faces.ravel()]).max() < 1e-6
