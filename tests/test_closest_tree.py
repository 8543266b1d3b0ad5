"""The compiled closest-point tree against libigl's AABB and a brute-force scan."""

import numpy as np
import pytest

from meshes import body_and_garment, grid_tube
from usd_skin_transfer.core import matching
from usd_skin_transfer.core.matching import BodySurface, match, vertex_normals
from usd_skin_transfer.core.native import closest_loops, jit


def queries(V, F, seed=0):
    """Garment-like points, points on vertices, edge midpoints, faces, and far away."""
    rng = np.random.default_rng(seed)
    on_faces = V[F[:, 0]] * 0.2 + V[F[:, 1]] * 0.3 + V[F[:, 2]] * 0.5
    mids = 0.5 * (V[F[:, 0]] + V[F[:, 1]])
    near = V[rng.integers(0, len(V), 300)] + rng.normal(scale=0.02, size=(300, 3))
    far = rng.normal(scale=3.0, size=(100, 3))
    return np.ascontiguousarray(np.vstack([V[:200], mids[:200], on_faces[:200], near, far]))


def compiled_query(V, F, P, leaf_size=closest_loops.LEAF_SIZE, compiled=True):
    wrap = jit.compiled if compiled else (lambda f: f)
    tree = wrap(closest_loops.bvh_nodes)(V, F, leaf_size)
    return wrap(closest_loops.closest_on_mesh)(V, F, *tree, P, 0, len(P))


def brute_force(V, F, P):
    """Every triangle for every point, lowest face on exact ties."""
    sq, face, point = np.full(len(P), np.inf), np.zeros(len(P), np.int64), np.zeros((len(P), 3))
    for q, p in enumerate(P):
        for f in range(len(F)):
            dist, *c = closest_loops._candidate(V, F, f, *p)
            if dist < sq[q]:
                sq[q], face[q], point[q] = dist, f, c
    return sq, face, point


@pytest.mark.parametrize("leaf_size", [1, 4, 7])
def test_compiled_tree_finds_what_libigl_finds(leaf_size):
    V, F, _, _, _ = body_and_garment()
    F = np.ascontiguousarray(F, dtype=np.int64)
    P = queries(V, F)
    sq, face, point = compiled_query(V, F, P, leaf_size)
    ref_sq, ref_face, ref_point = BodySurface(V, F, np.ones((len(V), 1))).igl_tree().squared_distance(V, F, P)
    assert np.allclose(sq, ref_sq, rtol=1e-12, atol=1e-15)
    assert np.allclose(point, ref_point, rtol=0, atol=1e-12)
    other = np.flatnonzero(face != ref_face)  # ties: another triangle at the same distance, to rounding
    assert other.size < len(P) // 2
    for q in other:
        tie, *_ = closest_loops._candidate(V, F, ref_face[q], *P[q])
        assert tie >= sq[q] and tie - sq[q] <= 1e-12 * max(sq[q], 1e-12)


def test_tree_equals_brute_force_with_degenerate_triangles_as_plain_python():
    V, F = grid_tube(6, 4, 0.15, 1.0)
    V = np.vstack([V, [[0.0, 0.5, 0.0], [0.05, 0.5, 0.0], [0.1, 0.5, 0.0]]])
    n = len(V)
    F = np.vstack([F, [[n - 3, n - 2, n - 1], [n - 3, n - 3, n - 2]]]).astype(np.int64)  # collinear, repeated
    P = queries(V, F, seed=1)[::7]
    expected = brute_force(V, F, P)
    for compiled in (False, True):
        got = compiled_query(V, F, P, leaf_size=2, compiled=compiled)
        assert np.array_equal(got[1], expected[1])
        assert np.allclose(got[0], expected[0], rtol=1e-14, atol=0) and np.allclose(got[2], expected[2], atol=1e-15)


def test_chunked_compiled_queries_equal_one_call(monkeypatch):
    Vb, Fb, Wb, Vg, _ = body_and_garment()
    monkeypatch.setattr(jit.THRESHOLDS, "closest_queries", 0)
    body = BodySurface(Vb, Fb, Wb)
    whole = body.closest_points(Vg)
    monkeypatch.setattr(matching, "QUERY_CHUNK", 37)  # uneven chunks, each starting cold
    split = body.closest_points(Vg)
    assert all(np.array_equal(a, b) for a, b in zip(whole, split))


def test_match_through_either_tree_gives_the_same_weights(monkeypatch):
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    normals = vertex_normals(Vg, Fg)
    aabb = match(BodySurface(Vb, Fb, Wb), Vg, normals, 0.05, 30.0, False)
    monkeypatch.setattr(jit.THRESHOLDS, "closest_queries", 0)
    tree = match(BodySurface(Vb, Fb, Wb), Vg, normals, 0.05, 30.0, False)
    assert abs(tree["weights"] - aabb["weights"]).max() < 1e-12
    assert np.array_equal(tree["matched"], aabb["matched"])
    assert np.allclose(tree["sq_dist"], aabb["sq_dist"], atol=1e-15)
