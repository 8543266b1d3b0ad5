"""The plain reference method on tiny meshes: each stage does what it documents."""

import igl
import numpy as np
import pytest

from meshes import flat_grid
from usd_skin_transfer.core.native import jit
from usd_skin_transfer.quality import reference as ref, reference_matching


def smooth_weights(V):
    """(n, 3) smooth, non-constant weights that sum to 1."""
    w = np.column_stack([1 + V[:, 0], 1 + V[:, 1], 1 + V[:, 0] * V[:, 1]])
    return w / w.sum(axis=1, keepdims=True)


@pytest.fixture(scope="module")
def body():
    V, F = flat_grid(11)
    return V, F, smooth_weights(V)


def test_identical_garment_matches_everywhere_and_copies_weights(body):
    V, F, W = body
    W_out, matched = ref.reference_transfer(V, F, W, V.copy(), F.copy())
    assert matched.all()
    np.testing.assert_allclose(W_out, W, atol=1e-12)


def test_distance_is_five_percent_of_garment_diagonal():
    V, _ = flat_grid(5, size=2.0)
    assert reference_matching.reference_distance(V) == pytest.approx(0.05 * np.sqrt(8.0))


def test_far_patch_is_unmatched_and_inpainted_smoothly():
    # the body has a square hole; the flat garment covers it, so its vertices deep
    # in the hole are farther than D from the body (all normals agree).
    V, F = flat_grid(21)
    centre = V[F].mean(axis=1)
    F_body = F[~((np.abs(centre[:, 0] - 0.5) < 0.25) & (np.abs(centre[:, 1] - 0.5) < 0.25))]
    W = np.column_stack([V[:, 0], 1 - V[:, 0]])            # a linear ramp and its complement
    D = reference_matching.reference_distance(V)
    far = (np.abs(V[:, 0] - 0.5) < 0.25 - D) & (np.abs(V[:, 1] - 0.5) < 0.25 - D)
    matched, W_closest = reference_matching.reference_match(V, F_body, W, V, F)
    np.testing.assert_array_equal(matched, ~far)
    W_in = ref.reference_inpaint(V, F, W_closest, matched)
    np.testing.assert_array_equal(W_in[matched], W_closest[matched])
    fixed = W_closest[matched, 0]
    assert fixed.min() < W_in[far, 0].min() and W_in[far, 0].max() < fixed.max()
    assert np.ptp(W_in[far, 0]) > 0.2                          # a blend, not a constant
    np.testing.assert_allclose(W_in.sum(axis=1), 1.0, atol=1e-9)
    # with the exact ramp as boundary values the energy reproduces the ramp
    W_ramp = ref.reference_inpaint(V, F, W, matched)
    np.testing.assert_allclose(W_ramp[far], W[far], atol=1e-8)


def test_curved_identical_garment_loses_rows_whose_dot_rounds_above_one():
    # Faithful to the sample: no clipping, so identical normals whose normalised
    # dot product rounds to 1 + eps give a NaN angle and the row is unmatched.
    V, F = flat_grid(15)
    V[:, 2] = 0.1 * np.sin(3 * V[:, 0]) * np.cos(2 * V[:, 1])
    matched, W_closest = reference_matching.reference_match(V, F, smooth_weights(V), V, F)
    sqrD, I, B = reference_matching.reference_closest_point(V, F, V)
    N = igl.per_vertex_normals(V, F)
    n1 = reference_matching.interpolate_barycentric(N, B, I, F)
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 = N / np.linalg.norm(N, axis=1, keepdims=True)
    dot = n1[:, 0] * n2[:, 0] + n1[:, 1] * n2[:, 1] + n1[:, 2] * n2[:, 2]
    np.testing.assert_array_equal(matched, ~(dot > 1))
    np.testing.assert_allclose(W_closest, smooth_weights(V), atol=1e-12)


def test_match_test_rejects_nan_angle_without_clipping():
    sqrD = np.zeros(4)
    n_body = np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, 0.0], [0, 0, 1.0]])
    n_garment = np.array([[0, 0, 2.0], [0, 0, 0.0], [0, 0, 1.0], [0, np.sin(0.7), np.cos(0.7)]])
    ok = reference_matching.reference_match_test(sqrD, n_body, n_garment, distance=1.0, max_angle=30.0)
    # aligned: ok; zero normal on either side: NaN angle -> rejected; 40 degrees: rejected
    np.testing.assert_array_equal(ok, [True, False, False, False])


def test_match_test_distance_is_inclusive():
    n = np.array([[0, 0, 1.0], [0, 0, 1.0]])
    ok = reference_matching.reference_match_test(np.array([0.25, 0.2500001]), n, n, distance=0.5)
    np.testing.assert_array_equal(ok, [True, False])


def test_flipped_garment_is_unmatched(body):
    V, F, W = body
    matched, _ = reference_matching.reference_match(V, F, W, V, F[:, ::-1])
    assert not matched.any()


def test_inpaint_without_anchor_raises(body):
    V, F, W = body
    with pytest.raises(ValueError):
        ref.reference_inpaint(V, F, W, np.zeros(len(V), bool))


def test_smoothing_region_grows_within_distance_of_seed():
    V = np.column_stack([np.arange(6.0), np.zeros(6), np.zeros(6)])   # a path 0-1-2-3-4-5
    adjacency = [[1], [0, 2], [1, 3], [2, 4], [3, 5], [4]]
    matched = np.array([True, True, False, True, True, True])
    region = ref.reference_smoothing_region(V, None, matched, distance=2.5, adjacency=adjacency)
    # from seed 2: 1 and 3 (distance 1), then 0 and 4 (distance 2); 5 is 3 away
    np.testing.assert_array_equal(region, [True, True, True, True, True, False])
    strict = ref.reference_smoothing_region(V, None, matched, distance=2.0, adjacency=adjacency)
    np.testing.assert_array_equal(strict, [False, True, True, True, False, False])


def test_smoothing_region_is_order_dependent():
    # seeds a (x=0) and b (x=2) both touch v (x=1); leaf w (1.5, 1) hangs off v and
    # is within D of b only.  Whichever seed comes first marks v and blocks the other.
    D = 1.5
    a, v, w, b = [0.0, 0, 0], [1.0, 0, 0], [1.5, 1.0, 0], [2.0, 0, 0]
    a_first = np.array([a, v, w, b])                   # indices a=0, v=1, w=2, b=3
    adjacency = [[1], [0, 2, 3], [1], [1]]
    matched = np.array([False, True, True, False])
    region = ref.reference_smoothing_region(a_first, None, matched, D, adjacency)
    np.testing.assert_array_equal(region, [True, True, False, True])   # w is 1.8 from a
    b_first = np.array([b, v, w, a])                   # same mesh, b seeded first
    region = ref.reference_smoothing_region(b_first, None, matched, D, adjacency)
    np.testing.assert_array_equal(region, [True, True, True, True])    # w is 1.1 from b


def test_smooth_is_in_place_gauss_seidel_in_index_order():
    adjacency = [[1], [0, 2], [1]]
    W = np.array([[0.0], [1.0], [0.0]])
    region = np.array([True, True, False])
    out = ref.reference_smooth(None, W, region, steps=1, alpha=0.2, adjacency=adjacency)
    w0 = 0.8 * 0.0 + 0.2 * 1.0
    w1 = 0.8 * 1.0 + 0.2 * (w0 + 0.0) / 2      # uses the already updated w0
    np.testing.assert_allclose(out[:, 0], [w0, w1, 0.0])
    np.testing.assert_array_equal(W, [[0.0], [1.0], [0.0]])   # input untouched


def test_smooth_keeps_constant_weights_and_leaves_outside_alone(body):
    V, F, _ = body
    W = np.tile([0.25, 0.75], (len(V), 1))
    region = V[:, 0] < 0.5
    out = ref.reference_smooth(F, W, region, steps=10)
    np.testing.assert_allclose(out, W, atol=1e-15)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "uncompiled"])
def test_smoothing_loop_equals_the_numpy_loop_to_the_last_bit(monkeypatch, compiled):
    V, F = flat_grid(9)
    adjacency = igl.adjacency_list(F) + [[]]    # and a point in no face: scaled by 1 - alpha
    W = np.random.default_rng(3).random((len(adjacency), 4))
    region = np.random.default_rng(4).random(len(adjacency)) < 0.6
    region[-1] = True
    expected = ref.reference_smooth(None, W, region, steps=3, alpha=0.2, adjacency=adjacency)  # the sample's loop
    monkeypatch.setattr(jit.THRESHOLDS, "reference_sweep_rows", 0)
    if not compiled:
        monkeypatch.setattr(jit, "compiled", lambda kernel: kernel)
    out = ref.reference_smooth(None, W, region, steps=3, alpha=0.2, adjacency=adjacency, compiled=True)
    np.testing.assert_array_equal(out, expected)
    assert out[-1, 0] == pytest.approx(0.8 ** 3 * W[-1, 0])   # three sweeps


def test_the_plain_method_smooths_in_python_unless_asked(monkeypatch, body):
    # benchmarks/speed.py times the authors' sample, Python loops and all.
    def no_compiling(kernel):
        raise AssertionError("compiled without being asked")

    monkeypatch.setattr(jit.THRESHOLDS, "reference_sweep_rows", 0)
    monkeypatch.setattr(jit, "compiled", no_compiling)
    V, F, W = body
    G = V.copy()
    G[V[:, 0] > 0.5, 2] += 0.5                          # half the garment off the body: inpainted, smoothed
    _, matched = ref.reference_transfer(V, F, W, G, F)
    assert 0 < matched.sum() < len(G)


def test_interpolation_reproduces_vertex_values_at_corners():
    V, F = flat_grid(3)
    A = np.arange(len(V) * 2, dtype=float).reshape(-1, 2)
    I = np.array([0, 0, 0])
    B = np.eye(3)
    np.testing.assert_array_equal(reference_matching.interpolate_barycentric(A, B, I, F), A[F[0]])


def test_closest_point_on_coplanar_body_is_exact(body):
    V, F, _ = body
    P = np.array([[0.33, 0.41, 0.02], [0.9, 0.1, -0.01]])
    sqrD, I, B = reference_matching.reference_closest_point(V, F, P)
    np.testing.assert_allclose(sqrD, [0.02 ** 2, 0.01 ** 2], rtol=1e-9)
    np.testing.assert_allclose(B.sum(axis=1), 1.0)
