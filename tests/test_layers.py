"""Inner layers of garments with thickness: matched though their normals face the body."""

import igl
import numpy as np
import pytest
import scipy.sparse as sp
from pxr import Sdf, Usd

import usdbuild
from meshes import body_weights, grid_tube, hemmed_tube, rotation, sphere, tube_body
from usd_skin_transfer import TransferSettings, transfer_stage, transfer_weights
from usd_skin_transfer.core import layers, rays
from usd_skin_transfer.core.matching import BodySurface


def test_hemmed_tube_is_wound_consistently():
    V, F, facing = hemmed_tube()
    N = igl.per_vertex_normals(V, F)
    radial = V[:, [0, 2]] / np.linalg.norm(V[:, [0, 2]], axis=1, keepdims=True)
    along = np.einsum("ij,ij->i", N[:, [0, 2]], radial)
    interior = np.abs(V[:, 1] - 0.1) > 1e-9  # away from the fold
    assert np.all(along[interior & ~facing] > 0.9)
    assert np.all(along[interior & facing & (V[:, 1] < 0.29)] < -0.9)


def test_facing_of_a_hem_is_matched_as_an_inner_layer():
    Vb, Fb, Wb = tube_body()
    V, F, facing = hemmed_tube()
    result = transfer_weights(Vb, Fb, Wb, V, F)
    inner = facing & (V[:, 1] > 0.11) & (V[:, 1] < 0.29)  # not the fold or the top edge
    assert result.inner_layer[inner].all()
    assert result.matched[inner].all() and not result.rejected_angle[inner].any()
    assert not result.inner_layer[~facing].any()
    assert result.timings["inner_layers"] >= 0.0
    off = transfer_weights(Vb, Fb, Wb, V, F, TransferSettings(inner_layers=False))
    assert not off.inner_layer.any()
    assert off.rejected_angle[inner].all() and off.inpainted[inner].all()


@pytest.mark.parametrize("size", [1e-3, 1e3])
def test_a_hem_is_found_at_any_size(size):
    # At a thousandth of its size (a dense garment in metres) libigl's rays met none of its faces.
    Vb, Fb, Wb = tube_body()
    V, F, facing = hemmed_tube()
    as_modelled = transfer_weights(Vb, Fb, Wb, V, F)
    resized = transfer_weights(Vb * size, Fb, Wb, V * size, F)
    assert as_modelled.inner_layer.sum() > 0
    assert np.array_equal(resized.inner_layer, as_modelled.inner_layer)
    assert np.abs(resized.weights - as_modelled.weights).max() < 1e-6


def test_inner_layer_copies_the_body_under_it():
    Vb, Fb, Wb = tube_body()
    V, F, facing = hemmed_tube()
    body = BodySurface(Vb, Fb, Wb)
    result = transfer_weights(None, None, None, V, F, TransferSettings(smooth_steps=0), body=body)
    inner = facing & (V[:, 1] > 0.11) & (V[:, 1] < 0.29)
    # The body's weights vary only along Y: the facing must carry those of its own height.
    expected = body_weights(V[inner])
    top = np.argmax(expected, axis=1)
    assert np.all(np.argmax(result.weights[inner], axis=1) == top)


def sleeve_beside_torso(with_arm):
    """A torso tube, optionally an arm tube beside it, and a sleeve around the arm.

    The sleeve's torso side faces the torso (opposite normals, within D); behind
    it, along its inward normal, lies the arm and then the sleeve's far side.
    """
    Vt, Ft = grid_tube(48, 40, 0.15, 1.0, depth=1.0)
    parts = [(Vt, Ft)]
    if with_arm:
        Va, Fa = grid_tube(24, 40, 0.025, 1.0, depth=1.0)
        parts.append((Va + [0.21, 0.0, 0.0], Fa))
    offsets = np.cumsum([0] + [len(v) for v, _ in parts])
    Vb = np.vstack([v for v, _ in parts])
    Fb = np.vstack([f + o for (_, f), o in zip(parts, offsets)])
    Vs, Fs = grid_tube(32, 40, 0.045, 1.0, depth=1.0)
    return Vb, Fb, body_weights(Vb), Vs + [0.21, 0.0, 0.0], Fs


@pytest.mark.parametrize("with_arm", [True, False])
def test_a_limb_behind_a_sleeve_is_not_an_outer_layer(with_arm):
    Vb, Fb, Wb, Vs, Fs = sleeve_beside_torso(with_arm)
    body = BodySurface(Vb, Fb, Wb)
    N = igl.per_vertex_normals(Vs, Fs)
    torso_side = np.flatnonzero((Vs[:, 0] < 0.17) & (Vs[:, 1] > 0.05) & (Vs[:, 1] < 0.95))
    assert torso_side.size >= 20
    # The sleeve's far side lies 9 cm behind its torso side: within reach 0.1 in both cases.
    behind, _ = layers.outer_layer_behind(rays.RayTarget(Vs, Fs), N, torso_side, 0.1,
                                       rays.RayTarget(body.V, body.F, body.igl_tree()))
    assert not behind.any() if with_arm else behind.all()


def test_sleeve_around_an_arm_gets_no_inner_layer():
    Vb, Fb, Wb, Vs, Fs = sleeve_beside_torso(with_arm=True)
    result = transfer_weights(Vb, Fb, Wb, Vs, Fs)
    assert result.rejected_angle.sum() >= 20  # its torso side faces the torso ...
    assert not result.inner_layer.any()       # ... but has the arm behind it


@pytest.mark.parametrize("with_arm", [True, False])
def test_a_sleeve_facing_the_torso_has_another_part_behind_it_only_round_an_arm(with_arm):
    Vb, Fb, Wb, Vs, Fs = sleeve_beside_torso(with_arm)
    body = BodySurface(Vb, Fb, Wb)
    torso_side = np.flatnonzero((Vs[:, 0] < 0.17) & (Vs[:, 1] > 0.05) & (Vs[:, 1] < 0.95))
    N = igl.per_vertex_normals(Vs, Fs)
    behind = layers.another_part_behind(Vs, N, torso_side, body, 0.05)
    assert behind.all() if with_arm else not behind.any()
    assert layers.another_part_behind(Vs, N, np.zeros(0, dtype=np.int64), body, 0.05).size == 0


def test_a_sleeve_facing_the_torso_is_not_pulled_to_it():
    Vb, Fb, _, Vs, Fs = sleeve_beside_torso(with_arm=True)
    torso = np.arange(len(Vb)) < 48 * 40  # the torso tube comes first
    # The arm shares the torso's joint, so a pull toward the torso could reach the sleeve.
    Wb = np.where(torso[:, None], [1.0, 0.0], [0.3, 0.7])
    result = transfer_weights(Vb, Fb, Wb, Vs, Fs)
    torso_side = np.flatnonzero((Vs[:, 0] < 0.17) & (Vs[:, 1] > 0.05) & (Vs[:, 1] < 0.95))
    assert result.rejected_angle[torso_side].all() and not result.matched[torso_side].any()
    W = result.weights.toarray() if sp.issparse(result.weights) else np.asarray(result.weights)
    # The arm's weights all round the sleeve (pulled, its torso side took 0.318 of the torso's joint).
    assert np.abs(W - [0.3, 0.7]).max() < 5e-3


def pad_between_legs():
    """Two leg tubes, one joint each, and a thin closed pad squeezed between them.

    Each side of the pad faces one leg 1 cm off it (opposite normals), and behind
    it, along its inward normal, lies the pad's other side, over the other leg.
    Closed and wound outwards, the pad keeps its outside.
    """
    Vl, Fl = grid_tube(32, 30, 0.1, 1.0, depth=1.0)
    Vb = np.vstack([Vl + [-0.135, 0.0, 0.0], Vl + [0.135, 0.0, 0.0]])
    Fb = np.vstack([Fl, Fl + len(Vl)])
    Wb = np.zeros((len(Vb), 2))
    Wb[:len(Vl), 0] = Wb[len(Vl):, 1] = 1.0
    Vp, Fp = sphere(np.zeros(3), 1.0, n_lat=41, n_lon=48)
    return Vb, Fb, Wb, Vp * [0.025, 0.3, 0.1] + [0.0, 0.5, 0.0], Fp


def test_a_pad_between_two_legs_copies_neither_side():
    Vb, Fb, Wb, Vp, Fp = pad_between_legs()
    result = transfer_weights(Vb, Fb, Wb, Vp, Fp)
    assert result.rejected_angle.sum() >= 40  # both sides face a leg ...
    assert not result.inner_layer.any()       # ... but the layer behind each lies over the other


def test_without_the_same_body_rule_the_pad_copies_both_legs(monkeypatch):
    Vb, Fb, Wb, Vp, Fp = pad_between_legs()
    monkeypatch.setattr(layers, "over_same_body", lambda body, weights, points: np.ones(len(points), bool))
    inner = transfer_weights(Vb, Fb, Wb, Vp, Fp).inner_layer
    assert (inner & (Vp[:, 0] > 0)).sum() >= 20 and (inner & (Vp[:, 0] < 0)).sum() >= 20


def _closest_weights(body, points):
    """(q,J) csr body weights at the closest body point of each of ``points``."""
    _, face, closest = body.closest_points(points)
    return body.interpolate(face, body.barycentric(face, closest))[0]


def test_over_same_body_needs_most_of_the_weight_in_common():
    Vb, Fb, Wb = tube_body()
    body = BodySurface(Vb, Fb, Wb)
    points = np.array([[0.16, 0.1, 0.0], [0.16, 0.9, 0.0]])  # beside the lowest and the highest joint
    low = _closest_weights(body, points[:1])
    assert layers.over_same_body(body, sp.vstack([low, low]).tocsr(), points).tolist() == [True, False]


def test_lone_candidates_are_dropped():
    Vb, Fb, Wb = tube_body()
    V, F, facing = hemmed_tube()
    body = BodySurface(Vb, Fb, Wb)
    lonely = np.zeros(len(V), dtype=bool)
    lonely[np.flatnonzero(facing & (np.abs(V[:, 1] - 0.2) < 0.02))[::6]] = True
    m = {"weights": _closest_weights(body, V), "cos": np.where(lonely, -1.0, 1.0),
         "inside": np.zeros(len(V), bool),
         "within_distance": lonely.copy(), "within_angle": ~lonely, "matched": np.zeros(len(V), bool),
         "sq_dist": np.full(len(V), 0.003 ** 2)}
    N = igl.per_vertex_normals(V, F)
    assert layers.inner_layer_points(V, F, N, m, body, 0.02, 30.0, 0.01).size == 0
    m["matched"] = facing & ~lonely  # the same points amid matched neighbours are kept
    kept = layers.inner_layer_points(V, F, N, m, body, 0.02, 30.0, 0.01)
    assert np.array_equal(kept, np.flatnonzero(lonely))


def test_neighbour_support_matches_a_loop_over_unique_neighbours():
    rng = np.random.default_rng(3)
    V, F = grid_tube(12, 6, 1.0, 1.0)
    F = np.vstack([F, [[0, 1, 70]]])  # a stray face adds neighbours, not duplicates
    V = np.vstack([V, [[2.0, 2.0, 2.0]]])
    matched = rng.random(len(V)) < 0.5
    points = np.array([0, 1, 5, 13, 40, 70, 71])
    got = layers.neighbour_support(F, len(V), matched, points)
    for k, p in enumerate(points):
        ring = {int(q) for f in F if p in f for q in f if q != p}
        expected = np.mean([matched[q] for q in ring]) if ring else 0.0
        assert got[k] == pytest.approx(expected)


def _hemmed_character(tmp_path):
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=())
    V, F, _ = hemmed_tube(n_around=24, n_outer=12, n_facing=5, y0=1.0, height=0.45)
    stage = Usd.Stage.Open(str(path))
    usdbuild.add_garment(stage, "/Char/Garments/Dress", V, np.full(len(F), 3), F.ravel(), skeleton=c.skeleton)
    stage.GetRootLayer().Save()
    del stage
    return path


def test_stage_report_counts_inner_layers_and_the_schema_turns_them_off(tmp_path):
    path = _hemmed_character(tmp_path)
    on = transfer_stage(path, tmp_path / "on.usda")
    dress, = on.garments
    assert dress.status == "bound" and dress.inner_layer > 20
    assert dress.verification == []  # UsdSkel's own skinning and UsdValidation on the written binding
    assert dress.settings["inner_layers"] is True
    stage = Usd.Stage.Open(str(path))
    stage.GetPrimAtPath("/Char/Garments/Dress").CreateAttribute(
        "skinTransfer:innerLayers", Sdf.ValueTypeNames.Bool).Set(False)
    stage.GetRootLayer().Save()
    del stage
    off, = transfer_stage(path, tmp_path / "off.usda").garments
    assert off.status == "bound" and off.inner_layer == 0
    assert off.rejected_angle >= dress.inner_layer
    assert off.sources["inner_layers"] == "prim"


def test_points_without_a_normal_are_never_inner_layers():
    Vb, Fb, Wb = tube_body()
    V, F, facing = hemmed_tube()
    body = BodySurface(Vb, Fb, Wb)
    N = igl.per_vertex_normals(V, F)
    inner = np.flatnonzero(facing & (np.abs(V[:, 1] - 0.2) < 0.02))
    N[inner] = 0.0
    m = {"weights": _closest_weights(body, V), "cos": np.where(facing, -1.0, 1.0),
         "inside": np.ones(len(V), bool),
         "within_distance": np.ones(len(V), bool), "within_angle": ~facing, "matched": ~facing,
         "sq_dist": np.full(len(V), 0.003 ** 2)}
    kept = layers.inner_layer_points(V, F, N, m, body, 0.02, 30.0, 0.01)
    assert kept.size > 0 and not np.isin(inner, kept).any()


def test_inpaint_mask_wins_over_inner_layers():
    Vb, Fb, Wb = tube_body()
    V, F, facing = hemmed_tube()
    mask = facing & (V[:, 1] < 0.2)
    result = transfer_weights(Vb, Fb, Wb, V, F, inpaint_mask=mask)
    assert not result.inner_layer[mask].any() and result.inpainted[mask].all()
    assert result.inner_layer[facing & ~mask & (V[:, 1] > 0.22) & (V[:, 1] < 0.29)].all()


@pytest.mark.parametrize("facing_radius, in_contact", [(0.165, True), (0.182, False)])
def test_only_an_inner_layer_in_contact_copies_the_body(facing_radius, in_contact):
    # A thick piece whose inner side stands off the body (a pad round a bent knee)
    # tears where it copies the body; an inner layer lies on it.
    Vb, Fb, Wb = tube_body()
    V, F, facing = hemmed_tube(radius=0.19, facing_radius=facing_radius)
    result = transfer_weights(Vb, Fb, Wb, V, F)
    D, gap = result.max_distance, facing_radius - 0.15
    contact = TransferSettings().contact_width * D
    assert (gap < contact) if in_contact else (contact < gap < D)
    inner = facing & (V[:, 1] > 0.11) & (V[:, 1] < 0.29)
    assert result.rejected_angle[inner].all() != in_contact
    assert result.inner_layer[inner].all() if in_contact else not result.inner_layer.any()


def test_a_ray_through_the_rim_of_the_outer_layer_meets_it_however_the_garment_is_turned():
    # A solidified garment's layers have their points in line, so a ray from the inner
    # rim runs exactly through the outer rim: straight, or tilted only one way, it passed
    # either side of it as a rotation rounded it.
    x, y = np.meshgrid(np.linspace(0.0, 1.0, 5), np.linspace(0.0, 1.0, 5))
    sheet = np.stack([x.ravel(), y.ravel(), np.full(25, 0.1)], axis=1)
    quads = [(5 * r + c, 5 * r + c + 1, 5 * (r + 1) + c + 1, 5 * (r + 1) + c) for r in range(4) for c in range(4)]
    F = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])  # wound along +z, with the ray
    V = np.vstack([sheet, [[0.5, 1.0, 0.0]]])  # the inner rim's point under the outer rim's
    far_body = np.array([[50.0, 50.0, 50.0], [51.0, 50.0, 50.0], [50.0, 51.0, 50.0]])
    met = []
    for seed in range(40):
        R = rotation(tuple(np.random.default_rng(seed).uniform(-1, 1, 3)), 360.0 * seed / 40)
        N = np.zeros((26, 3))
        N[25] = -(R @ [0.0, 0.0, 1.0])
        garment, body = rays.RayTarget(V @ R.T, F), rays.RayTarget(far_body @ R.T, np.array([[0, 1, 2]]))
        met.append(bool(layers.outer_layer_behind(garment, N, np.array([25]), 0.5, body)[0][0]))
    assert all(met)
