"""Back shells of double-sided garments: a piece a hair's breadth behind another, facing the other way."""

import igl
import numpy as np
import pytest
from scipy.spatial import cKDTree

from meshes import body_and_garment, grid_tube, rotation
from usd_skin_transfer import transfer_weights
from usd_skin_transfer.core import cleanup, shells
from usd_skin_transfer.core.matching import vertex_normals
from usd_skin_transfer.quality import metrics


def _with_back(V, F, offset, faces=None):
    """``(V, F)`` and a copy of ``F[faces]`` wound the other way on points ``offset`` behind them."""
    faces = np.arange(len(F)) if faces is None else faces
    used = np.unique(F[faces])
    N = vertex_normals(V, F)
    remap = np.full(len(V), -1)
    remap[used] = len(V) + np.arange(used.size)
    return np.vstack([V, V[used] - offset * N[used]]), np.vstack([F, remap[F[faces]][:, ::-1]])


def _D(V):
    return 0.05 * float(np.linalg.norm(np.ptp(V, axis=0)))


@pytest.mark.parametrize("offset", [0.01, 0.05])
def test_a_back_shell_moves_with_its_front(offset):
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    one_side = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    V2, F2 = _with_back(Vg, Fg, offset * _D(Vg))
    both = transfer_weights(Vb, Fb, Wb, V2, F2)
    n = len(Vg)
    assert both.back_shell[n:].all() and not both.back_shell[:n].any()
    # The front as if alone, but for D: the back's points tilt the principal axes D is measured in.
    assert np.abs(both.weights[:n] - one_side.weights).max() < 1e-4
    assert np.abs(both.weights[n:] - both.weights[:n]).max() < 1e-9  # the back: its front twin's
    assert not (both.matched | both.inpainted | both.fallback | both.unreferenced)[n:].any()
    assert both.matched[:n].sum() == one_side.matched.sum() > 0


def test_a_back_panel_on_part_of_a_garment_moves_with_it():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    panel = np.flatnonzero(Vg[Fg].mean(axis=1)[:, 0] > 0.1)  # the faces on one side
    V2, F2 = _with_back(Vg, Fg, 0.02 * _D(Vg), panel)
    both = transfer_weights(Vb, Fb, Wb, V2, F2)
    n = len(Vg)
    assert both.back_shell[n:].all()
    twin = np.unique(Fg[panel])
    assert np.abs(both.weights[n:] - both.weights[twin]).max() < 1e-9


def _own_back(offset, around=100, along=75):
    """A fine tube garment and, ``offset`` behind it and wound the other way, a back meshed on its own (coarser)."""
    front = grid_tube(160, 120, 0.16, 0.8, flare=0.2, y0=0.1)
    V, F = grid_tube(around, along, 0.16, 0.8, flare=0.2, y0=0.1)
    V = V - offset * vertex_normals(V, F)
    return np.vstack([front[0], V]), np.vstack([front[1], F[:, ::-1] + len(front[0])]), len(front[0])


def _bent(points, weights, degrees=40.0):
    """The tube posed: joint 1 turned about Z through the point (0, 0.5, 0)."""
    turn = np.eye(4)
    turn[:3, :3] = rotation([0, 0, 1], degrees).T  # row vectors
    to, back = np.eye(4), np.eye(4)
    to[3, :3], back[3, :3] = [0, -0.5, 0], [0, 0.5, 0]
    return metrics.lbs(points, weights, np.stack([np.eye(4), to @ turn @ back]))


def test_a_back_meshed_on_its_own_takes_its_fronts_weights_where_it_lies_on_it():
    Vb, Fb = grid_tube(40, 40, 0.15, 1.0)
    Wb = np.stack([1.0 - Vb[:, 1], Vb[:, 1]], axis=1)  # linear along the tube: no weight faded at the limit
    offset = 0.02 * 0.05 * 1.2
    V, F, n = _own_back(offset)
    both = transfer_weights(Vb, Fb, Wb, V, F)
    assert both.back_shell[n:].all() and not both.back_shell[:n].any()
    W, Fg = both.weights, F[:2 * 160 * 119]
    # Brute force: the closest point on the front's faces, the front's weights blended there.
    _, face, closest = igl.point_mesh_squared_distance(V[n:], V[:n], Fg)
    bary = igl.barycentric_coordinates(closest, *(V[Fg[face, k]] for k in range(3)))
    assert np.abs(W[n:] - np.einsum("qk,qkj->qj", bary, W[Fg[face]])).max() < 1e-6
    # Posed, the back stays where it lay behind the front; its nearest front point's copy pokes through.
    posed_front = _bent(V[:n], W[:n])
    twin = cKDTree(V[:n]).query(V[n:])[1]
    rest_gap = np.sqrt(igl.point_mesh_squared_distance(V[n:], V[:n], Fg)[0])
    moved, copy_moved = (np.abs(np.sqrt(igl.point_mesh_squared_distance(_bent(V[n:], X), posed_front, Fg)[0])
                                - rest_gap).max() for X in (W[n:], W[twin]))
    assert moved < 0.2 * offset < 0.5 * copy_moved


def test_a_back_copied_face_for_face_takes_its_twins_weights_exactly():
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    V2, F2 = _with_back(Vg, Fg, 0.02 * _D(Vg))
    labels, count = cleanup.vertex_components(F2, len(V2))
    front = shells.front_points(V2, vertex_normals(V2, F2), labels, count, _D(Vg))
    n = len(Vg)
    assert shells.copied_backs(F2[len(Fg):], front, Fg, labels, count)[n:].all()
    own_V, own_F, n = _own_back(0.001)
    labels, count = cleanup.vertex_components(own_F, len(own_V))
    front = shells.front_points(own_V, vertex_normals(own_V, own_F), labels, count, _D(own_V))
    assert (front[n:] >= 0).all()
    assert not shells.copied_backs(own_F[2 * 160 * 119:], front, own_F[:2 * 160 * 119], labels, count).any()


@pytest.mark.parametrize("layer", ["facing the same way", "beside it", "farther than the gap"])
def test_other_pieces_are_not_back_shells(layer):
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    D = _D(Vg)
    if layer == "facing the same way":  # a second layer over the first, wound like it
        V2, F2 = _with_back(Vg, Fg, -0.05 * D)
        F2[len(Fg):] = F2[len(Fg):, ::-1]
    elif layer == "beside it":
        V2, F2 = np.vstack([Vg, Vg + [3 * D, 0, 0]]), np.vstack([Fg, Fg[:, ::-1] + len(Vg)])
    else:
        V2, F2 = _with_back(Vg, Fg, 2 * shells.SHELL_GAP * D)
    assert not transfer_weights(Vb, Fb, Wb, V2, F2).back_shell.any()


def _brute_front_points(V, N, labels, count, D):
    """front_points without the candidates or the trees: every kept piece, every pair of points
    (pieces in the same order: largest first, among equals the one facing out first)."""
    front = np.full(len(V), -1)
    sizes = np.bincount(labels[labels >= 0], minlength=count)
    kept = []
    outward = shells._outwardness(V, N, labels, count)
    for p in sorted(range(count), key=lambda c: (-sizes[c], -outward[c], c)):
        P = np.flatnonzero(labels == p)
        for q in kept:
            Q = np.flatnonzero(labels == q)
            dist = np.linalg.norm(V[P][:, None] - V[Q][None], axis=2)
            twin = Q[np.argmin(dist, axis=1)]
            on = (dist.min(axis=1) <= shells.SHELL_GAP * D) & (np.einsum("ij,ij->i", N[P], N[twin]) < 0)
            if on.sum() >= shells.SHELL_COVER * P.size:
                front[P] = twin
                break
        else:
            kept.append(p)
    return front


def _assert_front_points_agree_with_brute_force(V, F):
    """front_points finds some back, and the same ones as :func:`_brute_front_points`."""
    N = vertex_normals(V, F)
    labels, count = cleanup.vertex_components(F, len(V))
    D = _D(V)
    got = shells.front_points(V, N, labels, count, D)
    assert (got >= 0).any()
    assert np.array_equal(got, _brute_front_points(V, N, labels, count, D))


@pytest.mark.parametrize("seed", range(4))
def test_front_points_agree_with_a_brute_force_search(seed):
    rng = np.random.default_rng(seed)
    parts = []
    for _ in range(6):  # small tubes, some with a back shell, some with a partial one, some alone
        V, F = grid_tube(8, 5, rng.uniform(0.05, 0.2), rng.uniform(0.2, 0.5))
        V = V + rng.uniform(-0.5, 0.5, size=3)
        kind = rng.integers(3)
        if kind:
            faces = None if kind == 1 else np.arange(len(F) // 2)
            V, F = _with_back(V, F, rng.uniform(0.0, 0.01), faces)
        parts.append((V, F))
    offsets = np.cumsum([0] + [len(v) for v, _ in parts])
    V = np.vstack([v for v, _ in parts])
    F = np.vstack([f + o for (_, f), o in zip(parts, offsets)])
    _assert_front_points_agree_with_brute_force(V, F)


@pytest.mark.parametrize("seed", range(4))
def test_front_points_of_hair_cards_agree_with_a_brute_force_search(seed):
    """Cards side by side, stacked facing the same way, and stacked back to back: only the
    last are backs, and the samples' pruning of candidates must not lose one."""
    rng = np.random.default_rng(seed)
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float) * 0.01
    V, F = [], []
    for card in range(60):
        corner = np.array([0.012 * (card % 10), 0.012 * (card // 10), 0.0])
        points = quad * rng.uniform(0.8, 1.2) + corner
        layers = [(points, [0, 1, 2, 0, 2, 3])]
        kind = rng.integers(3)
        if kind:  # a second card a hair's breadth behind, wound the other way (1) or the same way (2)
            layers.append((points + [0, 0, -1e-4], [0, 2, 1, 0, 3, 2] if kind == 1 else [0, 1, 2, 0, 2, 3]))
        for P, corners in layers:
            F.append(np.array(corners).reshape(2, 3) + sum(len(v) for v in V))
            V.append(P)
    V, F = np.vstack(V), np.vstack(F)
    _assert_front_points_agree_with_brute_force(V, F)


def test_a_stage_report_counts_the_back_shell_and_its_binding_verifies(tmp_path):
    from pxr import Usd

    import usdbuild
    from usd_skin_transfer import transfer_stage
    from usd_skin_transfer.quality.report import summary_line

    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=())
    P, counts, indices = usdbuild.garment_geometry()
    P = np.asarray(P, dtype=float)
    radial = P * [1, 0, 1] / np.linalg.norm(P * [1, 0, 1], axis=1, keepdims=True)
    back = P - 0.002 * radial  # 2 mm inside, its quads wound the other way
    quads = np.asarray(indices).reshape(-1, 4)
    stage = Usd.Stage.Open(str(path))
    usdbuild.add_garment(stage, "/Char/Garments/Cape", np.vstack([P, back]), np.concatenate([counts, counts]),
                         np.concatenate([quads.ravel(), (quads[:, ::-1] + len(P)).ravel()]), skeleton=c.skeleton)
    stage.GetRootLayer().Save()
    del stage
    cape, = transfer_stage(path, tmp_path / "out.usda").garments
    assert cape.status == "bound" and cape.back_shell == len(P)
    assert cape.matched + cape.inpainted + cape.fallback + cape.back_shell == cape.points
    assert cape.verification == []  # UsdSkel's own skinning and UsdValidation on the written binding
    assert f"{len(P)} on back shells" in summary_line(cape)
