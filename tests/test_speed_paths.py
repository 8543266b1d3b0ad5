"""Each speed path of the numeric core against the plain formulation it replaced."""

import dataclasses

import igl
import numpy as np
import pytest
import scipy.sparse as sp

from meshes import body_and_garment, grid_tube
from usd_skin_transfer import transfer_weights
from usd_skin_transfer.core import (
    cholesky,
    cleanup,
    influences,
    inpainting,
    laplacian,
    neighbourhood,
    orientation,
    smoothing,
)
from usd_skin_transfer.core.matching import vertex_normals
from usd_skin_transfer.core.native import geometry_loops, influence_loops, jit, topology_loops, weight_loops


def scrambled_faces(seed):
    """Garment faces with random flips, drops, duplicates and a non-manifold fin."""
    rng = np.random.default_rng(seed)
    _, _, _, _, F = body_and_garment()
    F = F.copy()
    flip = rng.random(len(F)) < rng.random()
    F[flip] = F[flip, ::-1]
    F = F[rng.random(len(F)) > 0.3 * rng.random()]
    if seed % 3 == 1:
        F = np.vstack([F, F[:5]])
    if seed % 3 == 2:
        F = np.vstack([F, [[F[0, 0], F[0, 1], F.max()]]])
    return np.ascontiguousarray(F[rng.permutation(len(F))], dtype=np.int64)


def moebius(k=12):
    F = []
    for i in range(k):
        a, b = 2 * i, 2 * i + 1
        c, d = (2 * i + 2, 2 * i + 3) if i < k - 1 else (1, 0)
        F += [[a, b, c], [b, d, c]]
    return np.array(F, dtype=np.int64)


@pytest.mark.parametrize("seed", range(8))
def test_oriented_faces_equal_bfs_orient(seed):
    F = scrambled_faces(seed)
    assert np.array_equal(orientation.oriented_faces(F), igl.bfs_orient(F)[0])


def test_consistent_winding_skips_the_patch_search(monkeypatch):
    _, _, _, _, F = body_and_garment()
    F = np.ascontiguousarray(F, dtype=np.int64)
    flipped = F.copy()
    flipped[7] = flipped[7, ::-1]
    assert orientation._consistently_wound(F) and not orientation._consistently_wound(flipped)
    assert not orientation._consistently_wound(np.vstack([F, F[:1]]))  # a doubled face
    monkeypatch.setattr(orientation, "_winding_flips", None)  # the fast path must not need it
    assert np.array_equal(orientation.oriented_faces(F), igl.bfs_orient(F)[0])


@pytest.mark.parametrize("seed", range(8))
def test_compiled_orientation_equals_bfs_orient(seed, monkeypatch):
    monkeypatch.setattr(jit.THRESHOLDS, "orientation_faces", 0)
    F = scrambled_faces(seed)
    assert np.array_equal(orientation.oriented_faces(F), igl.bfs_orient(F)[0])
    python = topology_loops.winding_flips(F, int(F.max()) + 1)  # the uncompiled twin
    numpy_flips = orientation._winding_flips(F)
    if python[0] < 0:
        assert numpy_flips is None
    else:
        assert np.array_equal(python.astype(bool), numpy_flips)


def test_compiled_orientation_declines_where_parity_is_undefined(monkeypatch):
    monkeypatch.setattr(jit.THRESHOLDS, "orientation_faces", 0)
    F = moebius()
    assert orientation._compiled_flips(F) is None
    assert np.array_equal(orientation.oriented_faces(F), igl.bfs_orient(F)[0])
    doubled = np.array([[0, 1, 2], [0, 2, 1], [1, 0, 3]])  # the same three points twice
    assert orientation._compiled_flips(doubled) is None and orientation._winding_flips(doubled) is None


def test_oriented_faces_fall_back_where_parity_is_undefined():
    F = moebius()
    assert orientation._winding_flips(F) is None
    assert np.array_equal(orientation.oriented_faces(F), igl.bfs_orient(F)[0])


def test_adjacency_equals_symmetrised_coo():
    F = scrambled_faces(1)
    n = F.max() + 2
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    A = sp.coo_matrix((np.ones(i.size), (i, j)), shape=(n, n)).tocsr()
    A = A + A.T
    A.setdiag(0)
    A.eliminate_zeros()
    fast = neighbourhood.adjacency(F, n)
    assert np.array_equal(fast.indptr, A.indptr) and np.array_equal(fast.indices, A.indices)
    assert np.all(fast.data == 1)


def test_vertex_normals_equal_add_at_accumulation():
    _, _, _, V, F = body_and_garment()
    P = V[F]
    face_n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    N = np.zeros_like(V)
    for k in range(3):
        np.add.at(N, F[:, k], face_n)
    expected = N / np.linalg.norm(N, axis=1, keepdims=True)
    assert np.array_equal(vertex_normals(V, F), expected)


def test_triangle_terms_equal_gathered_corner_formulas():
    V, F = grid_tube(14, 9, 1.0, 2.0, flare=0.4)
    V = V + np.random.default_rng(3).normal(scale=0.02, size=V.shape)
    P = V[F]
    cot, double_area = laplacian._corner_cotangents(V, F)
    cross = np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    assert laplacian.mollification(laplacian._edge_squares(V, F)) == 0.0  # no triangle needs it
    assert np.allclose(double_area, cross, rtol=1e-12, atol=0)
    for i in range(3):
        a, b = P[:, (i + 1) % 3] - P[:, i], P[:, (i + 2) % 3] - P[:, i]
        assert np.allclose(cot[:, i], np.einsum("ij,ij->i", a, b) / cross, rtol=1e-10, atol=1e-12)


def test_operator_rows_equal_rows_of_the_full_product():
    V, F = grid_tube(16, 12, 1.0, 2.0, flare=0.3)
    L = laplacian.cotangent_laplacian(V, F)
    mass = laplacian.voronoi_mass(V, F)
    Q = (L @ sp.diags(mass.sum() / mass) @ L - 300.0 * L).tocsr()
    rows = np.flatnonzero(V[:, 1] > 1.2)
    got = inpainting.InpaintingOperator(V, F, 300.0).rows(rows)
    assert abs(got - Q[rows]).max() <= 1e-14 * abs(Q).max()  # the sums run in another order


def test_sparse_and_dense_right_hand_sides_agree():
    V, F = grid_tube(16, 12, 1.0, 2.0)
    Q = inpainting.inpainting_operator(V, F, 1e-3)
    u = np.flatnonzero((V[:, 1] > 0.5) & (V[:, 1] < 1.5))
    B = sp.random(u.size, 7, density=0.1, format="csc", random_state=4)
    solve = cholesky.factorize(Q[u][:, u], "auto")
    assert np.allclose(solve(B), solve(B.toarray()), atol=1e-12)
    assert np.allclose(solve(B), np.linalg.solve(Q[u][:, u].toarray(), B.toarray()), atol=1e-8)


@pytest.mark.parametrize("min_count", [0, 3])
def test_row_ranks_equal_lexsort(min_count):
    rng = np.random.default_rng(5)
    dense = np.round(rng.random((300, 11)) * 4) / 4 * (rng.random((300, 11)) > 0.4)  # many ties
    W = sp.csr_matrix(dense)
    rows, ranks = influences._row_ranks(W, min_count)
    order = np.lexsort((-W.data, rows))
    expected = np.empty(W.nnz, dtype=np.int64)
    expected[order] = np.arange(W.nnz) - W.indptr[rows[order]]
    long_rows = np.diff(W.indptr)[rows] > min_count
    assert np.array_equal(ranks[long_rows], expected[long_rows])


def test_replace_rows_equals_masked_sum():
    rng = np.random.default_rng(6)
    W = sp.random(200, 9, density=0.4, format="csr", random_state=7)
    region = rng.random(200) < 0.4
    columns = np.array([1, 4, 5, 8])
    values = rng.random((region.sum(), columns.size)) * (rng.random((region.sum(), columns.size)) > 0.3)
    replaced = np.zeros((200, 9))
    replaced[np.ix_(np.flatnonzero(region), columns)] = values
    expected = W.toarray() * ~region[:, None] + replaced
    got = smoothing._replace_rows(W, region, values, columns)
    assert np.array_equal(got.toarray(), expected)
    assert got.has_canonical_format and np.all(got.data != 0)


@pytest.mark.parametrize("compiled", [True, False])
def test_replace_rows_kernel_equals_numpy(compiled):
    rng = np.random.default_rng(9)
    W = sp.random(300, 12, density=0.3, format="csr", random_state=3)
    W.data[::7] = 0.0  # explicit zeros are dropped on both sides
    region = rng.random(300) < 0.5
    columns = np.array([0, 2, 3, 7, 11], dtype=W.indices.dtype)
    values = rng.random((region.sum(), columns.size)) * (rng.random((region.sum(), columns.size)) > 0.4)
    expected = smoothing._replace_rows(W, region, values, columns)
    replace = jit.compiled(weight_loops.replace_rows) if compiled else weight_loops.replace_rows
    shuffled = np.random.default_rng(1).permutation(len(values))
    stored = np.empty_like(values)
    stored[shuffled] = values  # the kernel reads region row k from stored[shuffled[k]]
    indptr, indices, data = replace(W.indptr, W.indices, W.data, region, stored, shuffled, columns)
    assert np.array_equal(indptr, expected.indptr) and np.array_equal(indices, expected.indices)
    assert np.array_equal(data, expected.data)


@pytest.mark.parametrize("compiled", [True, False])
def test_dense_block_equals_sliced_toarray(compiled, monkeypatch):
    monkeypatch.setattr(jit, "numba_loaded", lambda: compiled)
    W = sp.random(400, 30, density=0.1, format="csr", random_state=4)
    rows = np.flatnonzero(np.random.default_rng(2).random(400) < 0.3)
    dense, active = smoothing._dense_block(W, rows)
    assert np.array_equal(active, np.unique(W[rows].indices))
    assert np.array_equal(dense, W[rows][:, active].toarray()) and dense.flags.c_contiguous


@pytest.mark.parametrize("kernel", ["compiled", "compiled on threads", "sparse"])
def test_every_sweep_kernel_equals_python_jacobi(kernel, monkeypatch):
    if kernel == "compiled on threads":
        monkeypatch.setattr(smoothing, "_PARALLEL_ROWS", 0)
    _, _, _, Vg, Fg = body_and_garment()
    rng = np.random.default_rng(8)
    W = sp.csr_matrix(rng.random((len(Vg), 4)) * (rng.random((len(Vg), 4)) > 0.5))
    region = neighbourhood.smoothing_region(Vg, Fg, Vg[:, 1] < 0.3, 0.05)
    chosen = smoothing.jacobi_sparse if kernel == "sparse" else smoothing.jacobi_compiled
    fast = smoothing.smooth(W, Fg, region, 10, 0.2, kernel=chosen)
    slow = smoothing.smooth(W, Fg, region, 10, 0.2, kernel=smoothing.jacobi_python)
    assert abs(fast - slow).max() < 1e-12
    per_point = rng.random(len(Vg)) * 0.4  # a strength for every point
    fast = smoothing.smooth(W, Fg, region, 10, per_point, kernel=chosen)
    slow = smoothing.smooth(W, Fg, region, 10, per_point, kernel=smoothing.jacobi_python)
    assert abs(fast - slow).max() < 1e-12


def test_replace_rows_drops_explicit_zeros_outside_the_region():
    W = sp.csr_matrix((np.array([0.0, 0.5, 0.25, 0.0]), np.array([0, 2, 1, 3]), np.array([0, 2, 3, 4])), shape=(3, 4))
    region = np.array([False, True, False])
    got = smoothing._replace_rows(W, region, np.array([[0.0, 0.7]]), np.array([0, 3]))
    assert np.array_equal(got.toarray(), [[0, 0, 0.5, 0], [0, 0, 0, 0.7], [0, 0, 0, 0]])
    assert np.all(got.data != 0)


def test_edge_lengths_equal_gathered_norms():
    _, _, _, V, F = body_and_garment()
    A = neighbourhood.adjacency(F, len(V))
    rows = np.repeat(np.arange(len(V)), np.diff(A.indptr))
    assert np.array_equal(neighbourhood.edge_lengths(V, A), np.linalg.norm(V[rows] - V[A.indices], axis=1))


def test_smoothing_region_equals_full_dijkstra():
    _, _, _, V, F = body_and_garment()
    A = neighbourhood.adjacency(F, len(V))
    rows = np.repeat(np.arange(len(V)), np.diff(A.indptr))
    lengths = np.maximum(np.linalg.norm(V[rows] - V[A.indices], axis=1), 1e-300)
    seeds = V[:, 1] < 0.3
    graph = sp.csr_matrix((lengths, A.indices, A.indptr), shape=A.shape)
    dist = sp.csgraph.dijkstra(graph, indices=np.flatnonzero(seeds), min_only=True)
    ring = (A @ seeds.astype(float)) > 0
    for D in (0.02, 0.05, 0.2):
        assert np.array_equal(neighbourhood.smoothing_region(V, F, seeds, D), seeds | ring | (dist <= D))
    assert (ring & (dist > 0.02)).any()  # the smallest D is shorter than some of the seeds' edges


@pytest.mark.parametrize("background", [True, False])
def test_smoothing_regions_solve_by_solve_equal_one_region_of_all_seeds(background):
    _, _, _, V, F = body_and_garment()
    first, second = V[:, 1] < 0.3, (V[:, 1] > 0.6) & (V[:, 0] > 0)
    regions = neighbourhood.SmoothingRegions(V, F, 0.05, background)
    regions.add(first)
    regions.add(second)
    A, region = regions.result()
    assert (A != neighbourhood.adjacency(F, len(V))).nnz == 0
    assert np.array_equal(region, neighbourhood.smoothing_region(V, F, first | second, 0.05))
    assert region[second].all() and region.sum() > (first | second).sum()


def test_whole_pipeline_with_the_region_found_beside_the_solve(monkeypatch):
    case = body_and_garment()
    plain = transfer_weights(*case)
    expected = plain.weights_csr
    assert plain.inpainted.any() and plain.smoothed.any()
    monkeypatch.setattr(neighbourhood.SmoothingRegions, "__init__", _background_regions)
    assert abs(transfer_weights(*case).weights_csr - expected).max() == 0.0


_plain_init = neighbourhood.SmoothingRegions.__init__


def _background_regions(self, V, F, max_distance, background):
    _plain_init(self, V, F, max_distance, True)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("compiled", [True, False])
def test_vertex_components_equal_unique_relabel(seed, compiled, monkeypatch):
    monkeypatch.setattr(jit, "numba_loaded", lambda: compiled)
    monkeypatch.setattr(jit.THRESHOLDS, "orientation_faces", 0 if compiled else 10**9)
    F = scrambled_faces(seed)
    n = int(F.max()) + 3  # trailing points in no face
    _, labels = sp.csgraph.connected_components(
        sp.coo_matrix((np.ones(2 * len(F)), (np.r_[F[:, 0], F[:, 1]], np.r_[F[:, 1], F[:, 2]])), shape=(n, n)),
        directed=False)
    referenced = np.isin(np.arange(n), F)
    expected = np.full(n, -1)
    used, expected[referenced] = np.unique(labels[referenced], return_inverse=True)
    got, count = cleanup.vertex_components(F, n)
    assert np.array_equal(got, expected) and count == used.size


@pytest.mark.parametrize("seed", range(4))
def test_dense_ranks_equal_unique_inverse(seed):
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 50, 300) * rng.integers(1, 4)  # gaps, values above n at times
    selected = rng.random(300) < 0.7
    used, inverse = np.unique(labels[selected], return_inverse=True)
    ranks, count = cleanup._dense_ranks(labels, selected)
    assert np.array_equal(ranks[selected], inverse) and np.all(ranks[~selected] == -1) and count == used.size


@pytest.mark.parametrize("seed", range(4))
def test_weld_map_equals_full_tree_pairs(seed):
    from scipy.spatial import cKDTree
    rng = np.random.default_rng(seed)
    V = np.round(rng.random((400, 3)) * 8) / 8  # a lattice: many shared coordinates
    V = np.vstack([V, V[:60] + rng.normal(scale=1e-4, size=(60, 3)), V[:20]])
    for tolerance in (0.0, 1e-4, 0.13):
        pairs = cKDTree(V).query_pairs(tolerance, output_type="ndarray")
        graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(V), len(V)))
        _, labels = sp.csgraph.connected_components(graph, directed=False)
        _, welded, rep = np.unique(labels, return_index=True, return_inverse=True)
        got_rep, got_welded = cleanup.weld_map(V, tolerance)
        assert np.array_equal(got_rep, rep) and np.array_equal(got_welded, welded)


@pytest.mark.parametrize("compiled", [True, False])
def test_normal_and_triangle_kernels_equal_numpy(compiled):
    from usd_skin_transfer.core import matching
    V, F = grid_tube(40, 30, 1.0, 2.0, flare=0.6)
    F = np.vstack([F, [[0, 0, 1]], [[2, 3, 2]]]).astype(np.int64)  # collapsed faces: mollified
    V = V + np.random.default_rng(5).normal(scale=1e-3, size=V.shape)
    run = jit.compiled if compiled else (lambda kernel: kernel)
    N, magnitude = run(geometry_loops.face_normal_sums)(V, F)
    N_np, magnitude_np = matching._face_normal_sums(V, F)
    assert np.array_equal(N, N_np) and np.array_equal(magnitude, magnitude_np)
    sq = run(geometry_loops.edge_squares)(V, F)
    assert np.array_equal(sq, laplacian._edge_squares(V, F))
    epsilon = laplacian.mollification(sq)
    assert epsilon > 0
    terms = run(geometry_loops.intrinsic_terms)(sq, epsilon)
    numpy_terms = laplacian._triangle_terms(V, F)  # numba is loaded, but this mesh is below the threshold
    assert all(np.array_equal(a, b) for a, b in zip(terms, numpy_terms))


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("mode", ["hard", "smooth"])
def test_compiled_influence_limit_equals_numpy(compiled, mode):
    from usd_skin_transfer.settings import TOLERANCES
    rng = np.random.default_rng(11)
    dense = rng.random((400, 30)) * (rng.random((400, 30)) > 0.4) - 0.03
    dense[::9, :6] = 0.25  # exact ties, broken by column
    dense[5] = 0.0  # an empty row
    dense[7, :2] = 1e-9  # below the weight floor
    W = sp.csr_matrix(dense)
    wrap = jit.compiled if compiled else (lambda f: f)
    for K in (1, 4, 8):
        expected = influences._limit(W, K, mode)  # the cut itself, before refilling tied rows
        indptr, indices, data = wrap(influence_loops.limit_rows)(W.indptr, W.indices, W.data, K, mode == "smooth",
                                                                 float(TOLERANCES.weight_floor))
        assert np.array_equal(indptr, expected.indptr) and np.array_equal(indices, expected.indices)
        assert np.allclose(data, expected.data, rtol=0, atol=1e-14)


def test_limit_influences_dispatches_to_the_compiled_rows(monkeypatch):
    rng = np.random.default_rng(12)
    W = sp.csr_matrix(rng.random((300, 20)) * (rng.random((300, 20)) > 0.5))
    expected = influences.limit_influences(W, 4)
    jit.compiled(influence_loops.limit_rows)  # numba loaded
    monkeypatch.setattr(jit.THRESHOLDS, "entries", 0)
    got = influences.limit_influences(W, 4)
    assert np.array_equal(got.indices, expected.indices) and abs(got - expected).max() < 1e-14


def test_compiled_weight_blend_equals_the_sparse_product(monkeypatch):
    from usd_skin_transfer.core import matching
    Vb, Fb, Wb, Vg, _ = body_and_garment()
    Fb = np.vstack([Fb, [[0, 0, 1]]])  # a repeated corner: its coordinates are merged
    body = matching.BodySurface(Vb, Fb, Wb)
    _, face, point = body.closest_points(Vg)
    face[:3] = len(Fb) - 1
    bary = body.barycentric(face, point)
    expected, normals = body.interpolate(face, bary)
    monkeypatch.setattr(jit, "numba_loaded", lambda: True)
    monkeypatch.setattr(jit.THRESHOLDS, "faces", 0)
    got, got_normals = body.interpolate(face, bary)
    expected.sort_indices()
    assert np.array_equal(got.indptr, expected.indptr) and np.array_equal(got.indices, expected.indices)
    assert np.array_equal(got.data, expected.data) and np.allclose(got_normals, normals, rtol=0, atol=1e-15)
    python = weight_loops.blend_rows(body.F[face], bary, body.W.indptr, body.W.indices, body.W.data, body.W.shape[1])
    assert all(np.array_equal(a, b) for a, b in zip(python, (got.indptr, got.indices, got.data)))


@pytest.mark.parametrize("compiled", [True, False])
def test_compiled_laplacian_equals_the_sparse_sums(compiled, monkeypatch):
    V, F = grid_tube(30, 20, 1.0, 2.0, flare=0.5)
    F = np.vstack([F, F[:3, ::-1], [[0, 1, 0]]]).astype(np.int64)  # flipped duplicates and a collapsed face
    V = np.vstack([V, [[9.0, 9.0, 9.0]]])  # a point in no face
    cot = laplacian._triangle_terms(V, F)[0]
    expected = laplacian._laplacian(F, cot, len(V))
    run = jit.compiled if compiled else (lambda kernel: kernel)
    indptr, indices, data = run(geometry_loops.cotangent_laplacian)(F, cot, len(V))
    got = sp.csr_matrix((data, indices, indptr), shape=expected.shape)
    assert np.array_equal(got.indptr, expected.indptr) and np.array_equal(got.indices, expected.indices)
    # The collapsed face's mollified needle has a cotangent ~1e5 on its self-loop, which
    # cancels on the diagonal: rounding there is relative to it.
    assert np.allclose(got.data, expected.data, rtol=1e-14, atol=1e-14 * np.abs(cot).max())


@pytest.mark.parametrize("compiled", [True, False])
def test_compiled_voronoi_mass_equals_numpy(compiled, monkeypatch):
    V, F = grid_tube(30, 20, 1.0, 2.0, flare=0.5)
    V = V + np.random.default_rng(3).normal(scale=0.02, size=V.shape)  # obtuse corners too
    F = np.vstack([F, [[0, 1, 0]]]).astype(np.int64)
    terms = laplacian._triangle_terms(V, F)
    expected = laplacian._voronoi(F, *terms, len(V) + 1)
    monkeypatch.setattr(jit, "numba_loaded", lambda: True)
    monkeypatch.setattr(jit.THRESHOLDS, "faces", 0)
    if not compiled:
        monkeypatch.setattr(jit, "compiled", lambda kernel: kernel)
    assert np.array_equal(laplacian._voronoi(F, *terms, len(V) + 1), expected)


def test_compiled_barycentric_equals_igl(monkeypatch):
    from usd_skin_transfer.core import matching
    Vb, Fb, Wb, Vg, _ = body_and_garment()
    Fb = np.vstack([Fb, [[0, 0, 1]]])  # a degenerate triangle: its first corner
    body = matching.BodySurface(Vb, Fb, Wb)
    _, face, point = body.closest_points(Vg)
    face[:4] = len(Fb) - 1
    expected = body.barycentric(face, point)
    monkeypatch.setattr(jit, "numba_loaded", lambda: True)
    monkeypatch.setattr(jit.THRESHOLDS, "faces", 0)
    got = body.barycentric(face, point)
    assert np.allclose(got, expected, rtol=0, atol=1e-12)
    python = geometry_loops.clipped_barycentric(np.ascontiguousarray(point), body.V, body.F[face])
    assert np.allclose(python, got, rtol=0, atol=1e-15)


def test_compiled_lower_triangle_equals_the_mask():
    A = sp.random(300, 300, density=0.05, format="csr", random_state=8)
    rows, cols, vals = jit.compiled(weight_loops.lower_triangle)(A.indptr, A.indices, A.data)
    lower = sp.tril(A).tocsr()
    got = sp.csr_matrix((vals, (rows, cols)), shape=A.shape)
    assert abs(got - lower).max() == 0 and got.nnz == lower.nnz


@pytest.mark.parametrize("compiled", [True, False])
def test_compiled_adjacency_and_edge_lengths_equal_numpy(compiled, monkeypatch):
    F = scrambled_faces(2)
    F = np.vstack([F, [[0, 0, 1]]])  # a collapsed face: no self loop
    n = int(F.max()) + 2
    V = np.random.default_rng(4).random((n, 3))
    expected = neighbourhood.adjacency(F, n)
    lengths = neighbourhood.edge_lengths(V, expected)
    monkeypatch.setattr(jit, "numba_loaded", lambda: True)
    monkeypatch.setattr(jit.THRESHOLDS, "faces", 0)
    if not compiled:
        monkeypatch.setattr(jit, "compiled", lambda kernel: kernel)
    got = neighbourhood.adjacency(F, n)
    assert np.array_equal(got.indptr, expected.indptr) and np.array_equal(got.indices, expected.indices)
    assert got.indices.dtype == expected.indices.dtype and np.all(got.data == 1)
    assert np.array_equal(neighbourhood.edge_lengths(V, got), lengths)


def test_compiled_everywhere_runs_the_pipeline_compiled_and_restores_the_thresholds():
    from usd_skin_transfer import transfer_weights
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    before = dataclasses.asdict(jit.THRESHOLDS)
    plain = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    with jit.compiled_everywhere():
        assert all(value == 0 for value in dataclasses.asdict(jit.THRESHOLDS).values())
        compiled = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    assert dataclasses.asdict(jit.THRESHOLDS) == before
    assert abs(compiled.weights_csr - plain.weights_csr).max() < 1e-10


def test_inpainted_points_near_fixed_ones_equal_a_search_from_every_fixed_point():
    V, F = grid_tube(30, 25, 1.0, 2.0, flare=0.5)
    V = V + np.random.default_rng(2).normal(scale=0.01, size=V.shape)
    inpainted = (V[:, 1] > 0.6) & (V[:, 1] < 1.7) | (np.random.default_rng(3).random(len(V)) < 0.05)
    A = neighbourhood.adjacency(F, len(V))
    before = (A.indptr.copy(), A.indices.copy(), A.data.copy())
    D = 0.3
    got = neighbourhood.near_fixed(V, A, inpainted, D)
    assert all(np.array_equal(a, b) for a, b in zip(before, (A.indptr, A.indices, A.data)))  # A untouched
    # brute force: every fixed point a seed, paths through any point
    expected = neighbourhood.smoothing_region(V, F, ~inpainted, D) & inpainted
    assert np.array_equal(got, expected) and 0 < got.sum() < inpainted.sum()
