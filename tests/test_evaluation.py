"""Evaluation metrics and baselines, on cases with known answers."""

import numpy as np
import pytest
import scipy.sparse as sp

from usd_skin_transfer.quality import baselines, evaluation as ev, metrics, reference_matching
from usd_skin_transfer.quality.body_axes import rotation_about
from usd_skin_transfer.quality.poses import Pose


def tube(n_around=16, n_along=21, radius=0.1, length=2.0):
    """Closed-ish cylinder along +Y: points (n,3), faces (m,3), outward orientation."""
    t = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    y = np.linspace(0, length, n_along)
    P = np.array([(radius * np.cos(a), h, radius * np.sin(a)) for h in y for a in t])
    F = []
    for i in range(n_along - 1):
        for j in range(n_around):
            a, b = i * n_around + j, i * n_around + (j + 1) % n_around
            c, d = a + n_around, b + n_around
            F += [(a, c, b), (b, c, d)]
    return P, np.array(F)


def bent_limb():
    """A two-joint limb: body points/faces, smooth weights (n,2), one 60° bend pose."""
    P, F = tube()
    s = np.clip((P[:, 1] - 0.8) / 0.4, 0.0, 1.0)          # blend across the "knee" at y=1
    W = np.stack([1 - s, s], axis=1)
    bend = np.stack([np.eye(4), rotation_about((0, 0, 1), 60.0, np.array([0.0, 1.0, 0.0]))])
    return P, F, W, [Pose("bend", bend)]


def vertex_normals(P, F):
    N = np.zeros_like(P)
    fn = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    for c in range(3):
        np.add.at(N, F[:, c], fn)
    return N / np.linalg.norm(N, axis=1, keepdims=True)


def test_lbs_matches_a_hand_computation():
    p = np.array([[1.0, 2.0, 3.0]])
    X = np.tile(np.eye(4), (2, 1, 1))
    X[0, 3, :3] = (10.0, 0.0, 0.0)                          # translate +10 x
    X[1, :3, :3] = [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]       # row-vector: (x,y,z) -> (-y, x, z)
    w = np.array([[0.25, 0.75]])
    expected = 0.25 * np.array([11.0, 2.0, 3.0]) + 0.75 * np.array([-2.0, 1.0, 3.0])
    assert np.allclose(metrics.lbs(p, w, X), expected)
    assert np.allclose(metrics.lbs(p, sp.csr_matrix(w), X), expected)


@pytest.mark.parametrize("block_rows", [32_768, 7])
def test_lbs_dense_and_sparse_agree(monkeypatch, block_rows):
    monkeypatch.setattr(metrics, "_LBS_BLOCK_ROWS", block_rows)   # 7: dense rows posed in many blocks
    P, F, W, poses = bent_limb()
    X = poses[0].skinning_transforms
    assert np.allclose(metrics.lbs(P, W, X), metrics.lbs(P, sp.csr_matrix(W), X))


def test_rigid_garment_has_zero_stretch_and_bad_follow():
    P, F, W, poses = bent_limb()
    G = P * np.array([1.02, 1.0, 1.02])                     # 2 mm outside the body
    rigid = np.zeros_like(W)
    rigid[:, 0] = 1.0
    D = metrics.matching_distance(G)
    s = metrics.stretch(G, F, rigid, poses)
    assert s["p99"] == 0.0 and s["p999"] == 0.0
    assert metrics.follow(G, rigid, P, F, W, poses, D) > 0.05


def test_a_garment_faces_the_body_when_its_normals_agree_with_the_body_beneath():
    P, F, W, poses = bent_limb()
    G = P * np.array([1.02, 1.0, 1.02])
    assert metrics.facing_the_body(G, F, P, F).all()
    assert not metrics.facing_the_body(G, F[:, ::-1], P, F).any()   # wound the other way: faces away
    loose = np.vstack([G, [[0.5, 1.0, 0.0]]])                       # a point in no face has no normal
    assert not metrics.facing_the_body(loose, F, P, F)[-1]


def test_follow_among_some_points_scores_only_those():
    P, F, W, poses = bent_limb()
    G = P * np.array([1.02, 1.0, 1.02])
    rigid = np.zeros_like(W)
    rigid[:, 0] = 1.0
    D = metrics.matching_distance(G)
    upper = G[:, 1] < 0.5                                   # far from the knee: rigid is right there
    assert metrics.follow(G, rigid, P, F, W, poses, D, among=upper) == pytest.approx(0.0, abs=1e-9)
    assert metrics.follow(G, rigid, P, F, W, poses, D, among=~upper) > 0.05
    assert np.isnan(metrics.follow(G, rigid, P, F, W, poses, D, among=np.zeros(len(G), bool)))


def test_one_closest_point_query_serves_every_figure(monkeypatch):
    P, F, W, poses = bent_limb()
    G = P * np.array([1.02, 1.0, 1.02])
    rigid = np.zeros_like(W)
    rigid[:, 0] = 1.0
    D = metrics.matching_distance(G)
    facing = metrics.facing_the_body(G, F, P, F)
    expected = (metrics.follows(G, rigid, P, F, W, poses, D, (None, facing)), facing,
                baselines.closest_point_weights(G, P, F, W), ev.garment_quality(G, F, rigid, P, F, W, poses))
    closest = reference_matching.reference_closest_point(P, F, G)

    def no_second_query(*args):
        raise AssertionError("the closest points were found again")

    for module in (metrics, reference_matching):
        monkeypatch.setattr(module, "reference_closest_point", no_second_query)
    assert metrics.follows(G, rigid, P, F, W, poses, D, (None, facing), closest) == expected[0]
    np.testing.assert_array_equal(metrics.facing_the_body(G, F, P, F, closest=closest), expected[1])
    np.testing.assert_array_equal(baselines.closest_point_weights(G, P, F, W, closest), expected[2])
    shared = ev.garment_quality(G, F, rigid, P, F, W, poses, closest=closest)
    assert (shared["follow"], shared["stretch_p999"]) == (expected[3]["follow"], expected[3]["stretch_p999"])


def test_offset_body_with_body_weights_scores_like_the_body():
    P, F, W, poses = bent_limb()
    G = P + 0.001 * vertex_normals(P, F)
    body, garment = metrics.stretch(P, F, W, poses), metrics.stretch(G, F, W, poses)
    assert body["p99"] > 0.01                               # the bend does stretch the body
    assert garment["p99"] == pytest.approx(body["p99"], rel=0.05)
    assert garment["p999"] == pytest.approx(body["p999"], rel=0.05)
    assert metrics.follow(G, W, P, F, W, poses, metrics.matching_distance(G)) < 1e-3


def test_stretch_shapes_and_per_edge():
    P, F, W, poses = bent_limb()
    s = metrics.stretch(P, F, W, poses)
    E = len(s["edges"])
    assert s["per_pose"].shape == (1, E) and s["per_edge"].shape == (E,)
    assert s["face_edges"].shape == F.shape and s["face_edges"].max() == E - 1


def test_weight_error():
    W = np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0]])
    assert metrics.weight_error(W, W)["mean_l1_half"] == 0.0
    T = np.array([[0.0, 1.0, 0.0], [0.5, 0.0, 0.5]])
    unused = np.array([False, False, True])
    e = metrics.weight_error(W, T, unused)
    assert e["mean_l1_half"] == pytest.approx((1.0 + 0.5) / 2)
    assert e["mean_l1_half_reliable"] == pytest.approx(1.0)   # row 2 has 50 % on an unused joint
    assert metrics.unused_joints(sp.csr_matrix(W)).tolist() == [False, False, True]


def test_closest_point_weights_copy_the_body():
    P, F, W, _ = bent_limb()
    G = P + 0.001 * vertex_normals(P, F)
    assert np.allclose(baselines.closest_point_weights(G, P, F, sp.csr_matrix(W)), W, atol=1e-6)


def test_plain_method_on_a_partly_matched_garment():
    P, F, W, _ = bent_limb()
    G = P + 0.001 * vertex_normals(P, F)
    far = (G[:, 1] > 0.9) & (G[:, 1] < 1.1)
    G[far] *= np.array([3.0, 1.0, 3.0])                    # a bulge that cannot match
    weights, info = baselines.plain_method_weights(G, F, P, F, W)
    assert info["failure"] is None and not info["matched"][far].any()
    assert np.allclose(weights.sum(axis=1), 1.0)
    assert weights[far, 1].min() > 0.05 and weights[far, 0].min() > 0.05   # inpainted blend


def test_plain_method_reports_failure_instead_of_crashing():
    P, F, W, _ = bent_limb()
    G = P * np.array([5.0, 1.0, 5.0])                      # nothing matches at all
    weights, info = baselines.plain_method_weights(G, F, P, F, W)
    assert weights is None and info["failure"]


def test_garment_quality_bundles_all_metrics():
    P, F, W, poses = bent_limb()
    q = ev.garment_quality(P, F, W, P, F, W, poses, truth=W)
    assert q["error"] == 0.0 and q["error_reliable"] == 0.0
    assert q["stretch_p99"] > 0 and q["follow"] == pytest.approx(0.0, abs=1e-9)
    failed = ev.garment_quality(P, F, None, P, F, W, poses)
    assert np.isnan(failed["stretch_p99"]) and failed["stretch"] is None


def test_plain_method_reports_an_unmatched_island():
    P, F, W, _ = bent_limb()
    G = P + 0.001 * vertex_normals(P, F)
    far = P + np.array([3.0, 0.0, 0.0])                    # a second piece, far from the body
    weights, info = baselines.plain_method_weights(np.vstack([G, far]), np.vstack([F, F + len(P)]), P, F, W)
    assert weights is None and info["failure"]


def test_anchored_plain_method_anchors_the_piece_with_no_match():
    P, F, W, _ = bent_limb()
    G = P + 0.001 * vertex_normals(P, F)
    far = P + np.array([3.0, 0.0, 0.0])                    # a second piece, far from the body
    V, faces = np.vstack([G, far]), np.vstack([F, F + len(P)])
    weights, info = baselines.anchored_plain_weights(V, faces, P, F, W)
    assert info["failure"] is None and np.allclose(weights.sum(axis=1), 1.0)
    anchored = info["matched"][len(P):]
    assert anchored.sum() == int(np.ceil(baselines.ANCHOR_FRACTION * len(P)))
    # the anchors are the far piece's points nearest the body: its inner side (smallest x)
    assert far[anchored, 0].max() <= far[~anchored, 0].min() + 1e-12
    matched_plain, _ = baselines.plain_method_weights(G, F, P, F, W)
    on_body, _ = baselines.anchored_plain_weights(G, F, P, F, W)
    assert np.allclose(on_body, matched_plain)             # every piece matched: the plain method


def test_anchored_plain_method_gives_points_in_no_face_their_closest_weights():
    P, F, W, _ = bent_limb()
    G = np.vstack([P + 0.001 * vertex_normals(P, F), P[:1] + 0.002])
    weights, info = baselines.anchored_plain_weights(G, F, P, F, W)
    assert info["matched"][-1] and np.allclose(weights[-1], W[0], atol=1e-3)


def test_top_influences_equals_a_loop_over_rows():
    rng = np.random.default_rng(4)
    W = rng.random((50, 7)) - 0.1                          # some negative overshoot
    W[3] = -0.2                                            # a row with nothing positive
    W[3, 5] = -0.1
    got = baselines.top_influences(W, 3)
    for row, out in zip(W, got):
        kept = np.clip(row, 0, None)
        kept[np.argsort(-kept, kind="stable")[3:]] = 0
        expected = kept / kept.sum() if kept.sum() > 0 else np.eye(7)[np.argmax(row)]
        assert np.allclose(out, expected)
    assert np.allclose(baselines.top_influences(W, 0).sum(axis=1), 1) and baselines.top_influences(None, 3) is None


def test_stretch_of_a_collapsing_edge_is_infinite():
    P, F, W, poses = bent_limb()
    zero = np.zeros_like(W)
    assert metrics.stretch(P, F, zero, poses)["p99"] == np.inf


def test_transfer_picture_is_written(tmp_path):
    pytest.importorskip("matplotlib")
    from usd_skin_transfer.quality.pictures import transfer_picture

    P, F, W, poses = bent_limb()
    n = len(P)
    status = (P[:, 1] < 1.0, P[:, 1] >= 1.0, np.zeros(n, dtype=bool))
    rigid = np.zeros_like(W)
    rigid[:, 0] = 1.0
    path = transfer_picture(tmp_path / "limb.png", "limb", P, F, status, rigid, W, poses)
    assert path.stat().st_size > 1000 and path.read_bytes()[:4] == b"\x89PNG"


def test_garment_quality_pipeline_keyword_form():
    from types import SimpleNamespace as NS

    from test_poses import skeleton

    paths, parents, bind = skeleton()
    P, F, _, _ = bent_limb()
    P = P * 0.3 + np.array([0.2, 1.0, 0.0]) - np.array([0.0, 0.3, 0.0])   # an "upper arm"
    W = np.zeros((len(P), len(paths)))
    W[:, 5] = 1.0                                                        # all on LeftArm
    body = NS(points=P, triangles=F, weights=sp.csr_matrix(W))
    q = ev.garment_quality(skeleton=NS(joints=paths, parents=parents, bind_transforms=bind),
                           body=body, garment=NS(points=P, triangles=F),
                           result=NS(weights=W), settings=None)
    assert "arms_raised" in q["poses"]
    assert q["stretch_p99"] == pytest.approx(0.0, abs=1e-9) and q["follow"] == pytest.approx(0.0, abs=1e-9)
    assert set(q["closest_point"]) == {"stretch_p99", "stretch_p999", "follow"}
    # The garment is the body itself: the plain method matches everything and scores like it.
    assert set(q["plain"]) == {"stretch_p99", "stretch_p999", "follow"}
    assert q["plain"]["stretch_p99"] == pytest.approx(0.0, abs=1e-9)
