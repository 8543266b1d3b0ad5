"""Each fast path of the numeric core against a brute-force or library twin."""

import igl
import numpy as np
import pytest
import scipy.sparse as sp

from meshes import body_and_garment, grid_tube, rotation
from usd_skin_transfer.core import cholesky, influences, inpainting, laplacian, neighbourhood, smoothing
from usd_skin_transfer.core.matching import BodySurface, vertex_normals


def brute_force_closest(P, V, F):
    """Closest point on each triangle by dense igl point-triangle distance, then argmin."""
    best = np.full(len(P), np.inf)
    for f in range(len(F)):
        d, _, _ = igl.point_mesh_squared_distance(P, V, F[f:f + 1])
        best = np.minimum(best, d)
    return best


def test_closest_point_matches_brute_force():
    Vb, Fb, Wb, Vg, _ = body_and_garment()
    Vb, Fb = Vb[:400], Fb[np.all(Fb < 400, axis=1)]
    body = BodySurface(Vb, Fb, Wb[:400])
    P = Vg[::7]
    sq, face, point = body.closest_points(P)
    assert np.allclose(sq, brute_force_closest(P, Vb, Fb), atol=1e-12)
    assert np.allclose(np.sum((point - P) ** 2, axis=1), sq, atol=1e-12)


def test_threaded_closest_point_queries_equal_one_call(monkeypatch):
    from usd_skin_transfer.core import matching
    Vb, Fb, Wb, Vg, _ = body_and_garment()
    body = BodySurface(Vb, Fb, Wb)
    whole = body.igl_tree().squared_distance(body.V, body.F, np.ascontiguousarray(Vg))
    monkeypatch.setattr(matching, "QUERY_CHUNK", 37)  # many uneven chunks on the pool
    split = body.closest_points(Vg)
    assert all(np.array_equal(a, b) for a, b in zip(whole, split))


def test_interpolated_weights_match_dense_barycentric_blend():
    Vb, Fb, Wb, Vg, _ = body_and_garment()
    body = BodySurface(Vb, Fb, Wb)
    _, face, point = body.closest_points(Vg)
    bary = body.barycentric(face, point)
    W, _ = body.interpolate(face, bary)
    dense = np.einsum("qk,qkj->qj", bary, Wb[Fb[face]])
    assert np.allclose(W.toarray(), dense, atol=1e-12)


def test_cotangent_laplacian_and_mass_match_libigl():
    V, F = grid_tube(12, 9, 1.0, 2.0, flare=0.4)
    L = laplacian.cotangent_laplacian(V, F)
    assert abs(L - igl.cotmatrix(V, F)).max() < 1e-10
    M = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    assert np.allclose(laplacian.voronoi_mass(V, F), M, rtol=1e-10)


def test_degenerate_triangles_keep_the_laplacian_finite():
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 1, 0], [1, 1, 0]], float)
    F = np.array([[0, 1, 3], [1, 2, 3], [0, 2, 1], [3, 4, 1]])  # a zero-area and a sliver face
    L = laplacian.cotangent_laplacian(V, F)
    assert np.all(np.isfinite(L.data))
    assert np.all(laplacian.voronoi_mass(V, F) > 0)


@pytest.mark.parametrize("solver", ["cholmod", "scipy"])
def test_region_solve_matches_dense_solve(solver):
    V, F = grid_tube(16, 12, 1.0, 2.0)
    Q = inpainting.inpainting_operator(V, F, 1e-3)
    rng = np.random.default_rng(0)
    W = sp.csr_matrix(rng.random((len(V), 3)))
    unknown = (V[:, 1] > 0.5) & (V[:, 1] < 1.5)
    X = inpainting.inpaint(Q, W, unknown, solver).toarray()
    u, k = np.flatnonzero(unknown), np.flatnonzero(~unknown)
    Qd = Q.toarray()
    dense = np.linalg.solve(Qd[np.ix_(u, u)], -Qd[np.ix_(u, k)] @ W.toarray()[k])
    assert np.allclose(X, dense, atol=1e-8)


def test_compiled_smoothing_equals_python_jacobi():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    rng = np.random.default_rng(1)
    W = sp.csr_matrix(rng.random((len(Vg), 4)) * (rng.random((len(Vg), 4)) > 0.5))
    seeds = Vg[:, 1] < 0.3
    region = neighbourhood.smoothing_region(Vg, Fg, seeds, 0.05)
    fast = smoothing.smooth(W, Fg, region, 10, 0.2)
    slow = smoothing.smooth(W, Fg, region, 10, 0.2, kernel=smoothing.jacobi_python)
    assert abs(fast - slow).max() < 1e-12
    outside = ~region
    assert abs(fast[outside] - W[outside]).max() == 0


def test_smoothing_region_is_the_edge_path_ball_of_the_seeds():
    V, F = grid_tube(20, 20, 1.0, 2.0)
    seeds = np.zeros(len(V), bool)
    seeds[0] = True
    region = neighbourhood.smoothing_region(V, F, seeds, 0.35)
    import scipy.sparse.csgraph as csgraph

    A = neighbourhood.adjacency(F, len(V)).tocoo()
    G = sp.csr_matrix((np.linalg.norm(V[A.row] - V[A.col], axis=1), (A.row, A.col)), shape=A.shape)
    dist = csgraph.dijkstra(G, indices=0)
    assert np.array_equal(region, dist <= 0.35)


def _strip_with_edges_longer_than_D():
    # Fixed points 0 and 2 on the left, inpainted 1 and 3 two units to the right: every
    # edge across the seam is longer than D = 0.5, as on a coarse LOD.
    V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0], [2, 1, 0], [4, 0, 0], [4, 1, 0]])
    F = np.array([[0, 1, 2], [1, 3, 2], [1, 4, 3], [4, 5, 3]])
    inpainted = np.array([False, True, False, True, True, True])
    return V, F, inpainted


def test_the_seam_is_in_both_regions_however_long_its_edges():
    V, F, inpainted = _strip_with_edges_longer_than_D()
    A = neighbourhood.adjacency(F, len(V))
    # The inpainted side of the seam (1, 3) is near the fixed points; 4 and 5, one long edge on, are not.
    assert neighbourhood.near_fixed(V, A, inpainted, 0.5).tolist() == [False, True, False, True, False, False]
    # The fixed side of the seam (0, 2) is in the smoothing region of the inpainted points.
    assert neighbourhood.smoothing_region(V, F, inpainted, 0.5).all()
    seeds = np.array([False, False, False, False, True, False])
    assert neighbourhood.smoothing_region(V, F, seeds, 0.5).tolist() == [False, True, False, True, True, True]


@pytest.mark.parametrize("mode", ["hard", "smooth"])
def test_influence_limit_against_per_row_loop(mode):
    rng = np.random.default_rng(2)
    dense = rng.random((50, 9)) * (rng.random((50, 9)) > 0.3) - 0.05
    out = influences.limit_influences(sp.csr_matrix(dense), 3, mode).toarray()
    for row, got in zip(dense, out):
        w = np.clip(row, 0, None)
        w = w / w.sum() if w.sum() > 0 else w
        order = np.argsort(-w, kind="stable")
        kept = np.zeros_like(w)
        if mode == "hard":
            kept[order[:3]] = w[order[:3]]
        else:
            kept[order[:3]] = w[order[:3]] - w[order[3]]
        kept = influences.fade_small(kept, influences.TOLERANCES.weight_floor)
        kept = kept / kept.sum()
        assert np.allclose(got, kept, atol=1e-12)
    assert np.all((out > 0).sum(axis=1) <= 3)


def test_pack_influences_sorted_and_padded():
    W = sp.csr_matrix(np.array([[0.2, 0.0, 0.8], [0.0, 1.0, 0.0]]))
    idx, w = influences.pack_influences(W, 3)
    assert idx.tolist() == [[2, 0, 0], [1, 0, 0]]
    assert np.allclose(w, [[0.8, 0.2, 0], [1, 0, 0]])


def test_vertex_normals_point_outwards_on_tube():
    V, F = grid_tube(16, 5, 1.0, 1.0)
    N = vertex_normals(V, F)
    radial = V.copy()
    radial[:, 1] = 0
    assert np.all(np.einsum("ij,ij->i", N, radial) > 0)


def test_a_point_only_on_a_face_of_collinear_points_has_no_normal():
    # Its face's normal is rounding's: normalised, it pointed anywhere, and elsewhere rotated.
    V, F = grid_tube(16, 5, 1.0, 1.0)
    a, b = F[7, 0], F[7, 1]
    V = np.vstack([V, (V[a] + V[b]) / 2])
    F = np.vstack([F, [[a, len(V) - 1, b]]])
    for R in (np.eye(3), rotation((0.3, -0.7, 0.2), 71.0)):
        N = vertex_normals(V @ R.T, F)
        assert np.all(N[-1] == 0.0) and np.allclose(np.linalg.norm(N[:-1], axis=1), 1.0)


@pytest.mark.parametrize("tolerance", [1e-9, 0.03])  # the sift thins the points, or gives up on them
def test_weld_map_matches_brute_force_with_clusters_of_copies(tolerance):
    import scipy.sparse.csgraph as csgraph
    from scipy.spatial.distance import cdist

    from usd_skin_transfer.core import cleanup

    rng = np.random.default_rng(0)
    P = rng.random((800, 3))
    P = np.vstack([P, P[:100], P[:30] + 1e-3 * tolerance, np.zeros((200, 3))])  # copies, near copies, a cluster
    P = P[rng.permutation(len(P))]
    rep, welded = cleanup.weld_map(P, tolerance)
    _, labels = csgraph.connected_components(sp.csr_matrix(cdist(P, P) <= tolerance), directed=False)
    _, expected_welded, expected_rep = np.unique(labels, return_index=True, return_inverse=True)
    assert np.array_equal(rep, expected_rep) and np.array_equal(welded, expected_welded)


def test_small_influences_fade_out_continuously():
    floor = influences.TOLERANCES.weight_floor
    w = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 3.0]) * floor
    assert np.allclose(influences.fade_small(w, floor), np.array([0, 0, 0, 1.0, 2.0, 3.0]) * floor)
    near = np.array([floor * (1 + 1e-12), floor * (1 - 1e-12), 2 * floor * (1 - 1e-12)])
    assert np.allclose(influences.fade_small(near, floor), [0, 0, 2 * floor], atol=1e-12)


@pytest.mark.parametrize("solver", ["cholmod", "scipy"])
def test_region_solve_with_a_closest_point_pull_matches_dense_solve(solver):
    V, F = grid_tube(16, 12, 1.0, 2.0)
    Q = inpainting.inpainting_operator(V, F, 300.0)
    rng = np.random.default_rng(3)
    W = sp.csr_matrix(rng.random((len(V), 3)))
    unknown = (V[:, 1] > 0.5) & (V[:, 1] < 1.5)
    p = np.where(V[:, 1] < 0.9, 50.0 * rng.random(len(V)), 0.0)  # part of the region pulled
    C = W.toarray()[:, [1, 2, 0]]  # targets on the boundary's joints
    X = inpainting.inpaint(Q, W, unknown, solver, prior=(p, sp.csr_matrix(C))).toarray()
    u, k = np.flatnonzero(unknown), np.flatnonzero(~unknown)
    Qd = Q.toarray()
    A = Qd[np.ix_(u, u)] + np.diag(p[u])
    dense = np.linalg.solve(A, -Qd[np.ix_(u, k)] @ W.toarray()[k] + p[u, None] * C[u])
    assert np.allclose(X, dense, atol=1e-8)


@pytest.mark.parametrize("fraction", [0.0, 1.0])  # always the dense solve / always the sparse one
def test_sparse_and_dense_right_hand_sides_solve_alike(fraction, monkeypatch):
    if not cholesky.cholmod_available():
        pytest.skip("kvxopt not installed")
    monkeypatch.setattr(cholesky.cholmod, "available", lambda: False)  # kvxopt's own API
    monkeypatch.setattr(cholesky, "_SPARSE_RHS_FRACTION", fraction)
    V, F = grid_tube(16, 12, 1.0, 2.0)
    Q = inpainting.inpainting_operator(V, F, 300.0)
    W = sp.csr_matrix(np.random.default_rng(5).random((len(V), 3)))
    unknown = (V[:, 1] > 0.5) & (V[:, 1] < 1.5)
    X = inpainting.inpaint(Q, W, unknown, "cholmod").toarray()
    u, k = np.flatnonzero(unknown), np.flatnonzero(~unknown)
    Qd = Q.toarray()
    assert np.allclose(X, np.linalg.solve(Qd[np.ix_(u, u)], -Qd[np.ix_(u, k)] @ W.toarray()[k]), atol=1e-8)


def test_smooth_cut_against_per_row_loop():
    rng = np.random.default_rng(3)
    dense = rng.random((60, 9)) * (rng.random((60, 9)) > 0.3)
    out = influences.limit_influences(sp.csr_matrix(dense), 3, "smooth").toarray()
    normalised = dense / dense.sum(axis=1, keepdims=True)
    for w, got in zip(normalised, out):
        order = np.argsort(-w, kind="stable")
        kept = np.zeros_like(w)
        kept[order[:3]] = np.maximum(w[order[:3]] - w[order[3]], 0.0)
        kept = influences.fade_small(kept, influences.TOLERANCES.weight_floor)
        expected = kept / kept.sum() if kept.sum() > 0 else got  # emptied rows are refilled (tested apart)
        assert np.allclose(got, expected, atol=1e-12)
    assert np.all((out > 0).sum(axis=1) <= 3) and np.allclose(out.sum(axis=1), 1.0)


def test_rows_the_smooth_cut_empties_take_the_hard_cut():
    W = sp.csr_matrix(np.array([[0.5, 0.5, 0.0], [0.6, 0.3, 0.1], [0.25, 0.25, 0.5]]))
    smooth = influences.limit_influences(W, 1, "smooth").toarray()
    hard = influences.limit_influences(W, 1, "hard").toarray()
    assert np.array_equal(smooth[0], hard[0]) and np.array_equal(smooth[0], [1.0, 0.0, 0.0])  # a tie: lower column
    assert np.array_equal(smooth[1], [1.0, 0.0, 0.0]) and np.array_equal(smooth[2], [0.0, 0.0, 1.0])
    assert np.allclose(smooth.sum(axis=1), 1.0)


def test_the_pull_brings_its_targets_joints_into_the_solve():
    # One fixed row on joint 0; the pull asks the far end for joint 2, which no fixed
    # row uses. Left out of the solve, joint 2 could never appear (the knight's scarf:
    # 2 of 250 points matched, on the head; its chest side pulled toward the clavicles).
    V, F = grid_tube(8, 12, 1.0, 2.0)
    n = len(V)
    Q = inpainting.InpaintingOperator(V, F, 300.0)
    fixed = np.zeros(n, dtype=bool)
    fixed[0] = True
    known = sp.csr_matrix((np.ones(1), ([0], [0])), shape=(n, 3))
    far = V[:, 1] > 1.5
    targets = sp.csr_matrix((np.ones(far.sum()), (np.flatnonzero(far), np.full(far.sum(), 2))), shape=(n, 3))
    strength = np.where(far, 1e3, 0.0)
    X = inpainting.inpaint(Q, known, ~fixed, prior=(strength, targets)).toarray()
    assert X[far[~fixed], 2].min() > 0.5


def test_a_piece_parked_far_away_does_not_weld_the_fine_detail():
    """A bead a millimetre across and a triangle 10⁴ units off: 2⁻²⁰ of that diagonal is
    wider than the bead's edges, so the median edge caps the tolerance."""
    from usd_skin_transfer.core import cleanup

    bead, faces = grid_tube(16, 8, 1e-3, 1e-3)
    V = np.vstack([bead, [[1e4, 0, 0], [1e4, 1, 0], [1e4, 0, 1]]])
    F = np.vstack([faces, [[len(bead), len(bead) + 1, len(bead) + 2]]])
    V = np.vstack([V, V[:5]])  # and a few copies, which are welded
    assert cleanup.weld_map(V, 2.0**-20 * cleanup.bounding_diagonal(V))[1].size < len(bead)
    assert cleanup.weld(V, F, cleanup.bounding_diagonal(V))[1].size == len(V) - 5
