"""transfer_weights: validity, invariances and every awkward-mesh rule."""

import numpy as np
import pytest

from meshes import body_and_garment, body_weights, grid_tube, rotation, tube_body
from usd_skin_transfer import TOLERANCES, TransferSettings, transfer_weights
from usd_skin_transfer.core.influences import fade_small
from usd_skin_transfer.core.matching import BodySurface
from usd_skin_transfer.errors import InputError, SkinTransferError


def assert_valid(result, n):
    W = result.weights
    assert W.shape[0] == n
    assert np.all(np.isfinite(W)) and W.min() >= 0
    assert np.allclose(W.sum(axis=1), 1, atol=1e-9)
    assert (W > 0).sum(axis=1).max() <= result.max_influences


def _closest_point_weights(V, Vb, Fb, Wb):
    """Brute force (libigl, not our search tree): (n,) squared distances to the body and
    (n,J) the body's weights blended at the closest points."""
    import igl

    sq_dist, face, point = igl.point_mesh_squared_distance(V, Vb, Fb)
    T = Fb[face]
    bary = igl.barycentric_coordinates(point, Vb[T[:, 0]], Vb[T[:, 1]], Vb[T[:, 2]])
    return sq_dist, np.einsum("qk,qkj->qj", bary, Wb[T])


def test_tight_garment_copies_closest_point_weights():
    Vb, Fb, Wb, _, _ = body_and_garment()
    Vg, Fg = grid_tube(30, 20, 0.152, 0.6, y0=0.2)
    result = transfer_weights(Vb, Fb, Wb, Vg, Fg, TransferSettings(max_influences=4))
    assert result.matched.all() and not result.inpainted.any()
    _, expected = _closest_point_weights(Vg, Vb, Fb, Wb)
    expected = fade_small(expected, TOLERANCES.weight_floor)  # engine-ready: influences under 1 % are dropped
    expected /= expected.sum(axis=1, keepdims=True)
    assert np.allclose(result.weights, expected, atol=1e-9)


def test_loose_hem_is_inpainted_and_result_valid():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    result = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    assert result.matched.any() and result.inpainted.any()
    assert result.rejected_distance[result.inpainted].any()
    assert_valid(result, len(Vg))
    assert set(result.timings) >= {"closest_point", "laplacian", "solve", "smoothing", "influences"}


def _distance_to(V, Vb, Fb):
    import igl

    return np.sqrt(igl.point_mesh_squared_distance(V, Vb, Fb)[0])


def test_smoothing_leaves_points_in_contact_with_the_body():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    smoothed = transfer_weights(Vb, Fb, Wb, Vg, Fg, TransferSettings(max_influences=8))
    raw = transfer_weights(Vb, Fb, Wb, Vg, Fg, TransferSettings(max_influences=8, smooth_steps=0))
    d = _distance_to(Vg, Vb, Fb) / smoothed.max_distance
    contact = d <= TransferSettings().contact_width
    changed = np.abs(smoothed.weights - raw.weights).max(axis=1) > 1e-12
    assert smoothed.smoothed[contact].any() and not changed[contact].any()
    assert changed[smoothed.smoothed & (d > 0.75)].any()  # off the body, the seam is smoothed


def test_smoothing_leaves_the_far_inside_of_a_large_inpainted_region():
    # A flared skirt: its hem flares far from the body, more than D from any matched point.
    Vb, Fb, Wb, _, _ = body_and_garment()
    Vg, Fg = grid_tube(48, 60, 0.16, 0.9, flare=0.6, y0=0.05)
    smoothed = transfer_weights(Vb, Fb, Wb, Vg, Fg, TransferSettings(max_influences=8))
    raw = transfer_weights(Vb, Fb, Wb, Vg, Fg, TransferSettings(max_influences=8, smooth_steps=0))
    changed = np.abs(smoothed.weights - raw.weights).max(axis=1) > 1e-12
    deep = smoothed.inpainted & ~smoothed.smoothed
    assert deep.sum() > 50 and not changed[deep].any()
    assert changed[smoothed.inpainted & smoothed.smoothed].any()  # next to the matched part, it is


def test_units_do_not_change_weights():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    metres = transfer_weights(Vb, Fb, Wb, Vg, Fg).weights
    centimetres = transfer_weights(Vb * 100, Fb, Wb, Vg * 100, Fg).weights
    assert np.abs(metres - centimetres).max() < 1e-6


def test_rigid_motion_does_not_change_weights():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    R, t = rotation([1, 2, 3], 37), np.array([3.0, -1.0, 2.0])
    before = transfer_weights(Vb, Fb, Wb, Vg, Fg).weights
    after = transfer_weights(Vb @ R.T + t, Fb, Wb, Vg @ R.T + t, Fg).weights
    assert np.abs(before - after).max() < 1e-6


def test_reversed_winding_gives_the_same_weights():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    before = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    after = transfer_weights(Vb, Fb, Wb, Vg, Fg[:, ::-1])
    assert after.flipped_pieces == 1
    assert np.abs(before.weights - after.weights).max() < 1e-9


def test_renumbered_points_and_faces_give_the_same_weights():
    # A re-export from a DCC may renumber a garment; its weights must not move.
    Vb, Fb, Wb, _, _ = body_and_garment()
    Vg, Fg = grid_tube(48, 60, 0.16, 0.9, flare=0.6, y0=0.05)  # a seam smoothed over many points
    rng = np.random.default_rng(3)
    points, faces = rng.permutation(len(Vg)), rng.permutation(len(Fg))
    new_id = np.argsort(points)
    before = transfer_weights(Vb, Fb, Wb, Vg, Fg).weights
    after = transfer_weights(Vb, Fb, Wb, Vg[points], np.roll(new_id[Fg[faces]], 1, axis=1)).weights
    assert np.abs(after[new_id] - before).max() < 1e-9


def test_half_flipped_faces_are_reoriented():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    mixed = Fg.copy()
    mixed[::2] = mixed[::2, ::-1]
    before = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    after = transfer_weights(Vb, Fb, Wb, Vg, mixed)
    assert np.array_equal(before.matched, after.matched)
    assert np.abs(before.weights - after.weights).max() < 1e-9


def _with_piece(Vg, Fg, Vp, Fp):
    return np.vstack([Vg, Vp]), np.vstack([Fg, Fp + len(Vg)])


def test_floating_button_hangs_on_the_garment():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    Vp, Fp = grid_tube(8, 3, 0.01, 0.01, y0=0.5)
    Vp[:, 0] += 0.25  # outside the shirt, beyond D from the body, closer to the shirt
    V, F = _with_piece(Vg, Fg, Vp, Fp)
    result = transfer_weights(Vb, Fb, Wb, V, F)
    piece = result.islands[1]
    assert piece.n_matched == 0 and piece.policy == "nearest-part"
    assert_valid(result, len(V))
    button = result.weights[len(Vg):]
    assert np.abs(button - button.mean(axis=0)).max() < 0.05  # moves as one


def test_flared_collar_relaxes_the_angle_test():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    # A ring standing straight out of the body: normals along ±Y, 90° off the body's.
    r = np.linspace(0.152, 0.2, 4)
    th = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    R, TH = np.meshgrid(r, th, indexing="ij")
    Vc = np.stack([R * np.cos(TH), np.full_like(R, 0.95), R * np.sin(TH)], -1).reshape(-1, 3)
    Fc = []
    for i in range(3):
        for j in range(24):
            a, b = i * 24 + j, i * 24 + (j + 1) % 24
            Fc += [[a, b, a + 24], [b, b + 24, a + 24]]
    V, F = _with_piece(Vg, Fg, Vc, np.array(Fc))
    result = transfer_weights(Vb, Fb, Wb, V, F)
    assert result.islands[1].policy == "relax-angle"
    assert_valid(result, len(V))


def test_hair_far_from_the_scalp_anchors_on_the_nearest_body_rim():
    Vb, Fb, Wb, _, _ = body_and_garment()
    Vh, Fh = grid_tube(20, 6, 0.3, 0.2, flare=0.2, y0=0.7)  # 15 cm and more off the body: beyond D
    result = transfer_weights(Vb, Fb, Wb, Vh, Fh)
    assert result.islands[0].policy == "nearest-body"
    assert result.fallback.any() and result.inpainted.any()
    assert_valid(result, len(Vh))


def test_piece_far_beyond_D_is_bound_rigidly_to_its_closest_approach():
    Vb, Fb, Wb, _, _ = body_and_garment()
    Vt, Ft = grid_tube(20, 6, 0.6, 0.2, y0=0.4)  # a hoop 45 cm off the body: more than 2 D
    result = transfer_weights(Vb, Fb, Wb, Vt, Ft)
    piece = result.islands[0]
    assert piece.policy == "detached" and piece.gap > 2 * result.max_distance
    W = result.weights.toarray() if hasattr(result.weights, "toarray") else np.asarray(result.weights)
    assert np.allclose(W, W[:1], atol=1e-12)  # one row everywhere: it moves rigidly, never stretches
    assert_valid(result, len(Vt))


def test_a_detached_piece_shares_its_tied_closest_approaches_so_a_rigid_motion_changes_nothing():
    Vb, Fb, Wb, _, _ = body_and_garment()
    Vt, Ft = grid_tube(20, 6, 0.6, 0.2, y0=0.4)  # a hoop around the body: a ring of equal approaches
    result = transfer_weights(Vb, Fb, Wb, Vt, Ft)
    R = rotation((0.3, 1.0, 0.2), 37.0)
    moved = transfer_weights(Vb @ R.T + 1.5, Fb, Wb, Vt @ R.T + 1.5, Ft)
    assert np.abs(moved.weights - result.weights).max() < 1e-9


@pytest.mark.parametrize("policy, expected", [("closest-point", "closest-point"), ("relax", "nearest-body"),
                                              ("nearest-part", "nearest-part")])
def test_island_policy_setting(policy, expected):
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    Vp, Fp = grid_tube(8, 3, 0.01, 0.01, y0=0.5)
    Vp[:, 0] += 0.25
    V, F = _with_piece(Vg, Fg, Vp, Fp)
    result = transfer_weights(Vb, Fb, Wb, V, F, TransferSettings(island_policy=policy))
    assert result.islands[1].policy == expected
    assert_valid(result, len(V))


def test_hundreds_of_loose_cards_each_get_a_fallback():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    rng = np.random.default_rng(0)
    k = 300
    th, y = rng.uniform(0, 2 * np.pi, k), rng.uniform(0.2, 0.9, k)
    r = 0.15 + rng.uniform(0.06, 0.12, k)
    corners = np.array([[0, 0, 0], [0.01, 0, 0], [0.01, 0.02, 0], [0, 0.02, 0]])
    cards = (np.stack([r * np.cos(th), y, 0.8 * r * np.sin(th)], 1)[:, None] + corners).reshape(-1, 3)
    faces = (np.arange(k)[:, None, None] * 4 + np.array([[0, 1, 2], [0, 2, 3]])).reshape(-1, 3)
    V, F = _with_piece(Vg, Fg, cards, faces)
    result = transfer_weights(Vb, Fb, Wb, V, F)
    assert len(result.islands) == k + 1
    unmatched = [i for i in result.islands if i.n_matched == 0]
    assert unmatched and all(i.policy in ("relax-angle", "nearest-part", "nearest-body") for i in unmatched)
    assert_valid(result, len(V))


def test_unreferenced_and_duplicated_points_get_weights():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    stray = np.array([[0.3, 0.5, 0.0], [5.0, 5.0, 5.0]])
    V = np.vstack([Vg, stray, Vg[:10]])  # 10 duplicates, unreferenced
    result = transfer_weights(Vb, Fb, Wb, V, Fg)
    assert_valid(result, len(V))
    assert result.unreferenced[len(Vg):len(Vg) + 2].all()
    assert np.allclose(result.weights[-10:], result.weights[:10])


def test_unwelded_seam_is_solved_as_one_surface():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    # Split the garment along one column of vertices: duplicate them and re-point half the faces.
    seam = np.flatnonzero(np.isclose(np.arctan2(Vg[:, 2], Vg[:, 0]), 0))
    V = np.vstack([Vg, Vg[seam]])
    remap = np.arange(len(Vg))
    remap[seam] = len(Vg) + np.arange(seam.size)
    F = Fg.copy()
    right = Vg[Fg].mean(axis=1)[:, 2] < 0
    F[right] = remap[Fg[right]]
    welded = transfer_weights(Vb, Fb, Wb, Vg, Fg).weights
    split = transfer_weights(Vb, Fb, Wb, V, F).weights
    assert np.abs(split[:len(Vg)] - welded).max() < 1e-9


def test_zero_area_and_sliver_faces_are_survived():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    F = np.vstack([Fg, [[0, 0, 1], [0, 1, 1]], [[0, 1, 2]]])
    V = Vg.copy()
    V[2] = V[1] + 1e-12  # sliver
    assert_valid(transfer_weights(Vb, Fb, Wb, V, F), len(V))


def test_garment_with_no_faces_copies_the_body():
    Vb, Fb, Wb, Vg, _ = body_and_garment()
    result = transfer_weights(Vb, Fb, Wb, Vg[:20], np.zeros((0, 3), int))
    assert_valid(result, 20)
    assert result.fallback.all()


@pytest.mark.parametrize("scale", [1e-4, 1e4])
def test_tiny_and_huge_garments(scale):
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    result = transfer_weights(Vb * scale, Fb, Wb, Vg * scale, Fg)
    assert_valid(result, len(Vg))


def test_garment_much_larger_than_the_body():
    Vb, Fb, Wb, _, _ = body_and_garment()
    Vg, Fg = grid_tube(30, 10, 3.0, 4.0, y0=-1.5)
    result = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    assert_valid(result, len(Vg))


def test_inpaint_mask_forces_inpainting():
    Vb, Fb, Wb, _, _ = body_and_garment()
    Vg, Fg = grid_tube(30, 20, 0.152, 0.6, y0=0.2)
    mask = (Vg[:, 1] > 0.4) & (Vg[:, 1] < 0.5)
    result = transfer_weights(Vb, Fb, Wb, Vg, Fg, inpaint_mask=mask)
    assert np.array_equal(result.masked, mask)
    assert not result.matched[mask].any() and result.inpainted[mask].all()
    assert result.matched[~mask].all()


def test_body_is_reused_across_garments():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    body = BodySurface(Vb, Fb, Wb)
    a = transfer_weights(None, None, None, Vg, Fg, body=body).weights
    b = transfer_weights(Vb, Fb, Wb, Vg, Fg).weights
    assert np.array_equal(a, b)


def test_max_influences_defaults_to_the_body_maximum():
    Vb, Fb, _, Vg, Fg = body_and_garment()
    Wb = body_weights(Vb, n_joints=6)
    Wb[Wb < np.sort(Wb, axis=1)[:, -2:-1]] = 0  # two influences per body vertex
    Wb /= Wb.sum(axis=1, keepdims=True)
    result = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    assert result.max_influences == 2
    assert_valid(result, len(Vg))


@pytest.mark.parametrize("bad", ["nan", "index", "shape"])
def test_bad_garment_arrays_raise(bad):
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    V, F = Vg.copy(), Fg.copy()
    if bad == "nan":
        V[3] = np.nan
    elif bad == "index":
        F[0, 0] = len(V) + 5
    else:
        V = V[:, :2]
    with pytest.raises(InputError):
        transfer_weights(Vb, Fb, Wb, V, F)


def test_bad_body_arrays_raise():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    with pytest.raises(SkinTransferError):
        transfer_weights(Vb, Fb, Wb[:-1], Vg, Fg)
    W = Wb.copy()
    W[0, 0] = np.inf
    with pytest.raises(SkinTransferError):
        transfer_weights(Vb, Fb, W, Vg, Fg)


def test_closest_point_pull_moves_angle_rejected_points_within_D_toward_the_body():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    pure = transfer_weights(Vb, Fb, Wb, Vg, Fg, TransferSettings(closest_prior=0.0))
    pulled = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    assert_valid(pulled, len(Vg))
    assert np.array_equal(pure.inpainted, pulled.inpainted)  # the pull changes weights, not the match
    _, closest = _closest_point_weights(Vg, Vb, Fb, Wb)
    near = pure.inpainted & pure.rejected_angle  # within D, normals off: pulled
    assert near.any()
    gap = lambda r: np.abs(np.asarray(r.weights)[near] - closest[near]).sum(axis=1).mean()  # noqa: E731
    assert gap(pulled) < gap(pure)


def _stepped_sleeve(gap):
    """A tube garment on the tube body, standing ``gap`` farther off above y = 0.5."""
    Vg, Fg = grid_tube(48, 40, 0.16, 0.8, y0=0.1, depth=1.0)
    radial = np.hypot(Vg[:, 0], Vg[:, 2])
    step = gap * np.clip((Vg[:, 1] - 0.45) / 0.1, 0.0, 1.0)
    Vg[:, [0, 2]] *= ((radial + step) / radial)[:, None]
    return Vg, Fg


def test_the_pull_reaches_points_standing_beyond_D_whose_normals_agree():
    # The upper part stands 1.3 D off the body, its normals the body's: it keeps nearer
    # the body's weights beneath it than inpainting from the lower part alone gives it.
    Vb, Fb, Wb = tube_body()
    Vg, Fg = _stepped_sleeve(0.065)
    stopped = transfer_weights(Vb, Fb, Wb, Vg, Fg, TransferSettings(pull_reach=1.0))
    reaching = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    assert_valid(reaching, len(Vg))
    sq_dist, closest = _closest_point_weights(Vg, Vb, Fb, Wb)
    D = reaching.max_distance
    far = stopped.inpainted & (sq_dist > D * D)
    assert far.sum() >= 100 and np.all(sq_dist[far] < 4 * D * D)
    gap = lambda r: np.abs(np.asarray(r.weights)[far] - closest[far]).sum(axis=1).mean()  # noqa: E731
    assert gap(reaching) < 0.8 * gap(stopped)


def test_the_pull_does_not_depend_on_the_dirichlet_weight():
    # Without the Dirichlet term the energy is the paper's; the pull must stay as strong.
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    settings = TransferSettings(dirichlet_weight=0.0)
    pure = transfer_weights(Vb, Fb, Wb, Vg, Fg, settings.replace(closest_prior=0.0))
    pulled = transfer_weights(Vb, Fb, Wb, Vg, Fg, settings)
    near = pure.inpainted & pure.rejected_angle
    assert near.any()
    assert np.abs(np.asarray(pulled.weights)[near] - np.asarray(pure.weights)[near]).max() > 1e-3
