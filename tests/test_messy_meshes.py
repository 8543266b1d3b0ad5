"""No valid garment is refused: meshes as real assets send them bind with valid weights.

The Laplacian is negative semi-definite by construction (mollified intrinsic
cotangents), so every inpainting region that touches a fixed row is solvable;
these tests check that on generated messy meshes, end to end and operator by
operator. Invalid input (NaN, indices out of range) stays a clear error.
"""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, example, given, settings, strategies as st

from meshes import body_weights, grid_tube, rotation
from messy_meshes import (
    DEFECTS,
    back_shell_of_its_own,
    bowtie,
    coincident_faces,
    double_sided_shell,
    flipped_faces,
    loose_points,
    messy_body,
    messy_garment,
    moved_off,
    needle_fan,
    nonmanifold_edges,
    slivers,
    tiny_pieces,
    welded_patch_inside_out,
    zero_area_faces,
)
from usd_skin_transfer import TransferSettings, transfer_weights
from usd_skin_transfer.core import BodySurface, cleanup, inpainting, laplacian
from usd_skin_transfer.errors import InputError

BODY_V, BODY_F = grid_tube(24, 24, 0.15, 1.0)
BODY = BodySurface(BODY_V, BODY_F, body_weights(BODY_V))

defect_lists = st.lists(st.sampled_from(DEFECTS), min_size=1, max_size=5)


def assert_binds(result, n):
    W = result.weights
    assert W.shape[0] == n and np.all(np.isfinite(W)) and W.min() >= 0
    assert np.allclose(W.sum(axis=1), 1.0, atol=1e-9)  # no point without weights
    assert (W > 0).sum(axis=1).max() <= result.max_influences


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), defects=defect_lists, solver=st.sampled_from(["auto", "scipy"]))
# A patch welded after loose points: the generator once picked a point in no face.
@example(seed=795873, defects=[loose_points, welded_patch_inside_out, loose_points, moved_off], solver="auto")
# A fan of needles 1e-8 wide whose region a float could not factor (found by a random run).
@example(seed=106311754, defects=[needle_fan, slivers, nonmanifold_edges, welded_patch_inside_out], solver="auto")
def test_messy_garments_bind_validly(seed, defects, solver):
    V, F = messy_garment(seed, defects)
    assert_binds(transfer_weights(None, None, None, V, F, TransferSettings(solver=solver), body=BODY), len(V))


BODY_DEFECTS = [d for d in DEFECTS if d is not moved_off]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), body_defects=st.lists(st.sampled_from(BODY_DEFECTS), min_size=1, max_size=4),
       defects=st.lists(st.sampled_from(DEFECTS), max_size=3), unpainted=st.sampled_from([0.0, 0.05, 0.5]))
def test_messy_bodies_bind_messy_garments_validly(seed, body_defects, defects, unpainted):
    # Bodies come as messy as garments, and with points no one painted.
    Vb, Fb, Wb = messy_body(seed, body_defects, unpainted)
    V, F = messy_garment(seed, defects)
    assert_binds(transfer_weights(Vb, Fb, Wb, V, F), len(V))


def test_a_region_a_float_cannot_factor_is_factored_with_a_weak_spring(caplog, monkeypatch):
    # Welded at float32's resolution, the needles of this fan are one point each and the
    # region factors; welded only where points coincide to 10⁻⁹, it is the system the
    # spring is there for.
    monkeypatch.setattr(cleanup, "TOLERANCES", dataclasses.replace(cleanup.TOLERANCES, merge=1e-9))
    V, F = messy_garment(106311754, [needle_fan, slivers, nonmanifold_edges, welded_patch_inside_out])
    with caplog.at_level("WARNING", logger="usd_skin_transfer.core.inpainting"):
        shifted = transfer_weights(None, None, None, V, F, body=BODY)
    assert "could not be factored as it is" in caplog.text
    assert_binds(shifted, len(V))
    # Whether the LU solve factors it as it is depends on SuperLU's pivoting (scipy 1.17 finds
    # it exactly singular); either way it binds, and the two differ only on the needles'
    # points, whose weights no float resolves (each within 1e-7 of the size from another).
    lu = transfer_weights(None, None, None, V, F, TransferSettings(solver="scipy"), body=BODY)
    assert_binds(lu, len(V))
    differ = np.abs(shifted.weights - lu.weights).max(axis=1) > 1e-3
    gaps = np.sort(np.linalg.norm(V[differ][:, None] - V[None], axis=2), axis=1)[:, 1]
    assert differ.sum() < 20 and np.all(gaps < 1e-7 * np.linalg.norm(np.ptp(V, axis=0)))



@pytest.mark.parametrize("defect", DEFECTS, ids=lambda d: d.__name__)
def test_each_defect_alone_binds_validly(defect):
    for seed in range(5):
        V, F = messy_garment(seed, [defect])
        assert_binds(transfer_weights(None, None, None, V, F, body=BODY), len(V))


# Messy garments random runs found to change their weights when moved rigidly with the
# body: (seed, defects, axis, angle, translation, scale).
MOVED = {
    # The point a face on collinear points adds had that face's rounding for a normal.
    "collinear_face_normal": (994788118, [bowtie, flipped_faces, zero_area_faces],
                              (-0.2639414060196694, -0.9959475839713956, -0.6138342392647977), 356.7103844073145,
                              (5.7386856365281, -7.574377452576759, -5.484573695797312), 11.67632588449641),
    "collinear_face_on_a_double_sided_shell": (
        934593487, [double_sided_shell, zero_area_faces, welded_patch_inside_out],
        (-0.5812197435815987, 0.7613726266539167, 0.3627402335281231), 97.75585204331323,
        (5.412316261888375, -4.725355819363188, 8.211213844791978), 0.13376291321873962),
    # Sunk into the body, the tube's top ring looks across it at the far wall's rim: the ray
    # met it as it lay and passed over it moved.
    "ray_through_the_far_rim": (2386136666, [moved_off, tiny_pieces],
                                (0.848842213843128, 0.22897670317804852, 0.053622630423579176), 307.8568720700868,
                                (-4.343043245207374, 2.6229351497788613, -8.745742322878147), 0.6388487869836027),
    # A face listed twice, its patch then wound across the edges of four faces, met a ray
    # at one distance facing both ways, and the tree chose which one by rounding.
    "coincident_faces_wound_apart": (
        1373524900, [back_shell_of_its_own, coincident_faces],
        (-0.3885223466452734, -0.534281660158983, 0.5609300967592536), 224.329331554336,
        (3.6638941960297107, 1.5606294772971356, -7.3007969535688755), 63.83131933559659),
}


@pytest.mark.parametrize("name", MOVED)
def test_messy_garments_found_to_change_when_moved_no_longer_do(name):
    seed, defects, axis, angle, t, scale = MOVED[name]
    V, F = messy_garment(seed, defects)
    R = rotation(axis, angle)
    W = body_weights(BODY_V)
    base = transfer_weights(BODY_V, BODY_F, W, V, F).weights
    moved = transfer_weights((BODY_V @ R.T + t) * scale, BODY_F, W, (V @ R.T + np.array(t)) * scale, F).weights
    assert np.abs(moved - base).max() < 1e-6


@pytest.mark.parametrize("seed, defects", [
    (1595821680, [nonmanifold_edges, double_sided_shell]),  # a shell and its back, as many points each
    (7562531, [moved_off, tiny_pieces, tiny_pieces]),  # two tiny triangles, each the other's back
], ids=["double_sided_shell", "tiny_backs"])
def test_which_of_two_equal_shells_is_the_front_does_not_follow_the_points_order(seed, defects):
    V, F = messy_garment(seed, defects)
    W = body_weights(BODY_V)
    base = transfer_weights(BODY_V, BODY_F, W, V, F).weights
    for order in range(3):
        points = np.random.default_rng(order).permutation(len(V))
        new_id = np.argsort(points)
        renumbered = transfer_weights(BODY_V, BODY_F, W, V[points], new_id[F]).weights
        assert np.abs(renumbered[new_id] - base).max() < 1e-9


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), defects=defect_lists)
def test_laplacian_is_negative_semidefinite_and_every_face_point_has_area(seed, defects):
    V, F = messy_garment(seed, defects)
    L, mass = laplacian.laplacian_and_mass(V, F)
    eigenvalues = np.linalg.eigvalsh(L.toarray())
    assert eigenvalues.max() <= 1e-9 * max(1.0, -eigenvalues.min())
    assert np.allclose(np.asarray(L.sum(axis=1)).ravel(), 0.0, atol=1e-9 * abs(L).max())
    in_face = np.zeros(len(V), dtype=bool)
    in_face[F.ravel()] = True
    assert np.all(mass[in_face] > 0)


def test_every_mollified_triangle_is_a_true_triangle():
    # cot A cot B + cot B cot C + cot C cot A = 1 for any triangle: the identity
    # that makes its stiffness matrix positive semi-definite.
    V, F = messy_garment(7, [zero_area_faces, zero_area_faces])
    F = np.vstack([F, [[0, 1, 0]]])  # and a face collapsed onto an edge
    cot, double_area, _ = laplacian._triangle_terms(V, F)
    assert np.all(double_area > 0) and np.all(np.isfinite(cot))
    identity = cot[0] * cot[1] + cot[1] * cot[2] + cot[2] * cot[0]
    assert np.allclose(identity, 1.0, rtol=1e-6)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), defects=defect_lists)
def test_every_region_touching_a_fixed_row_has_a_positive_definite_system(seed, defects):
    V, F = messy_garment(seed, defects)
    rng = np.random.default_rng(seed)
    Q = inpainting.inpainting_operator(V, F, 300.0).toarray()
    fixed = rng.random(len(V)) < 0.3
    unknown = np.flatnonzero(~fixed)
    count, labels = sp.csgraph.connected_components(sp.csr_matrix(Q[np.ix_(unknown, unknown)]), directed=False)
    touches = np.abs(Q[np.ix_(unknown, np.flatnonzero(fixed))]).sum(axis=1) > 0
    for region in range(count):
        rows = unknown[labels == region]
        if touches[labels == region].any():
            np.linalg.cholesky(Q[np.ix_(rows, rows)])  # raises LinAlgError if not positive definite


@pytest.mark.parametrize("break_it, message", [
    (lambda V, F: (np.where(np.arange(len(V))[:, None] == 3, np.nan, V), F), "NaN"),
    (lambda V, F: (V, np.vstack([F, [[0, 1, len(V)]]])), "out of range"),
])
def test_invalid_garments_stay_a_clear_error(break_it, message):
    V, F = break_it(*messy_garment(1, [zero_area_faces]))
    with pytest.raises(InputError, match=message):
        transfer_weights(None, None, None, V, F, body=BODY)


def _two_legs(gap):
    """Two tube legs ``gap`` apart, each fully weighted to its own joint: V, F, W (n,2)."""
    leg, F = grid_tube(24, 24, 0.1, 1.0, depth=1.0)
    V = np.vstack([leg - [0.1 + gap / 2, 0, 0], leg + [0.1 + gap / 2, 0, 0]])
    F = np.vstack([F, F + len(leg)])
    W = np.zeros((len(V), 2))
    W[: len(V) // 2, 0] = W[len(V) // 2:, 1] = 1.0
    return V, F, W


def test_unpainted_body_points_take_the_weights_of_their_own_leg():
    # Real bodies come with points no one painted (a seam, an eye socket): a garment point
    # copying one would be left with no weight. The inside of the left leg lies 0.01 from
    # the right leg through the air and 0.14 from its own painted half along the skin.
    V, F, W = _two_legs(0.01)
    unpainted = np.zeros(len(V), dtype=bool)
    unpainted[: len(V) // 2] = V[: len(V) // 2, 0] > -0.1
    got = BodySurface(V, F, np.where(unpainted[:, None], 0.0, W)).W.toarray()
    assert np.abs(got - W).max() < 1e-9
    garment_V, garment_F = grid_tube(24, 12, 0.11, 0.6, y0=0.2, depth=1.0)
    garment_V = garment_V - [0.105, 0, 0]
    result = transfer_weights(V, F, np.where(unpainted[:, None], 0.0, W), garment_V, garment_F)
    assert_binds(result, len(garment_V))
    assert result.weights[:, 1].max() < 0.05  # the left trouser leg does not follow the right leg


def test_an_unpainted_band_blends_from_one_rim_to_the_other():
    # A step from joint 0 to joint 1 at mid-height, the band across it unpainted: the fill
    # is harmonic, so it rises ring by ring instead of keeping the step (or moving it).
    V, F = grid_tube(24, 24, 0.15, 1.0, depth=1.0)
    W = np.zeros((len(V), 2))
    W[V[:, 1] < 0.5, 0] = W[V[:, 1] >= 0.5, 1] = 1.0
    band = np.abs(V[:, 1] - 0.5) < 0.2
    filled = BodySurface(V, F, np.where(band[:, None], 0.0, W)).W.toarray()
    assert np.allclose(filled.sum(axis=1), 1.0) and np.array_equal(filled[~band], W[~band])
    rings = np.unique(V[band, 1])
    upper = np.array([filled[band & (V[:, 1] == y), 1].mean() for y in rings])
    assert np.all(np.diff(upper) > 0) and np.abs(np.diff(np.concatenate([[0.0], upper, [1.0]]))).max() < 0.25
    spread = max(np.ptp(filled[band & (V[:, 1] == y), 1]) for y in rings)
    assert spread < 0.05  # the same around each ring


def test_an_unpainted_piece_of_the_body_takes_the_nearest_weights_in_space():
    V, F, W = _two_legs(0.01)
    eye, eye_F = grid_tube(6, 3, 0.01, 0.02, y0=1.1, depth=1.0)
    eye = eye + [0.12, 0, 0]  # above the right leg, joined to nothing
    V, F = np.vstack([V, eye]), np.vstack([F, eye_F + len(V)])
    W = np.vstack([W, np.zeros((len(eye), 2))])
    filled = BodySurface(V, F, W).W.toarray()
    assert np.array_equal(filled[-len(eye):], np.tile([0.0, 1.0], (len(eye), 1)))


def test_a_body_with_unweighted_points_gives_every_garment_point_a_weight():
    W = body_weights(BODY_V)
    unpainted = np.where((np.abs(BODY_V[:, 1] - 0.5) < 0.2)[:, None], 0.0, W)
    V, F = grid_tube(24, 12, 0.17, 0.6, y0=0.2)
    assert_binds(transfer_weights(BODY_V, BODY_F, unpainted, V, F), len(V))


def test_a_body_with_no_weight_at_all_is_a_clear_error():
    with pytest.raises(InputError, match="no positive weight"):
        BodySurface(BODY_V, BODY_F, np.zeros((len(BODY_V), 4)))


@pytest.mark.parametrize("seed", range(6))
def test_the_nearest_painted_point_along_the_rim_is_the_nearest_of_all(seed):
    # Brute force: Dijkstra over the whole body from every painted point.
    import scipy.sparse.csgraph as csgraph

    from usd_skin_transfer.core.geometry import mesh_edges
    from usd_skin_transfer.core.source_weights import nearest_along_edges

    V, F, W = messy_body(seed, [DEFECTS[seed % len(DEFECTS)], nonmanifold_edges], 0.3)
    weighted = W.sum(axis=1) > 0
    nearest, dist = nearest_along_edges(V, F, weighted)
    E, _ = mesh_edges(F)
    length = np.maximum(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1), np.finfo(float).tiny)
    graph = sp.csr_matrix((length, (E[:, 0], E[:, 1])), shape=(len(V), len(V)))
    full = csgraph.dijkstra(graph, directed=False, indices=np.flatnonzero(weighted), min_only=True)
    full[weighted] = np.inf
    finite = np.isfinite(full)
    assert np.array_equal(finite, nearest >= 0) and np.allclose(dist[finite], full[finite], rtol=1e-12)
    assert weighted[nearest[finite]].all()
