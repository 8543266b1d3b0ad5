"""Which pieces are turned: closed pieces keep their outside, and inner layers do not vote."""

import igl
import numpy as np
import pytest

from meshes import body_and_garment, body_weights, flat_grid, hemmed_tube, ring, ring_strip, sphere, tube_body
from usd_skin_transfer import transfer_weights
from usd_skin_transfer.core import cleanup, layers, winding

CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
# Outward winding (counter-clockwise seen from outside).
CUBE_F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                   [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])


def volumes(V, F, pieces=None):
    labels, count = cleanup.vertex_components(F, len(V))
    return winding.enclosed_volumes(V, F, labels[F[:, 0]], np.arange(count) if pieces is None else np.asarray(pieces))


def test_a_closed_cube_encloses_its_volume_with_its_winding():
    assert volumes(CUBE_V, CUBE_F) == pytest.approx([1.0])
    assert volumes(CUBE_V, CUBE_F[:, ::-1]) == pytest.approx([-1.0])
    assert volumes(CUBE_V * 2.0 + 1e6, CUBE_F) == pytest.approx([8.0], rel=1e-9)  # far off: digits kept


def test_an_open_or_non_manifold_piece_encloses_nothing():
    assert np.isnan(volumes(CUBE_V, CUBE_F[:-1])).all()
    extra = np.vstack([CUBE_V, [[0.5, -1.0, 0.5]]])
    fin = np.vstack([CUBE_F, [[0, 1, 8]]])  # a third face on the edge 0-1
    assert np.isnan(volumes(extra, fin)).all()


def test_only_the_pieces_asked_for_are_measured():
    V = np.vstack([CUBE_V, CUBE_V * 3.0 + 5.0])
    F = np.vstack([CUBE_F[:-1], CUBE_F + 8])  # an open cube, then a closed one of volume 27
    got = volumes(V, F, [1])
    assert got == pytest.approx([27.0])
    both = volumes(V, F)
    assert np.isnan(both[0]) and both[1] == pytest.approx(27.0)


def test_a_closed_pad_against_the_body_is_not_turned_inside_out():
    # The pad's side that touches the body faces it, as a closed solid's does: the
    # near-body vote says "wound inwards", its enclosed volume says otherwise.
    Vb, Fb, Wb = tube_body()
    Vp, Fp = sphere(np.array([0.19, 0.5, 0.0]), 0.04)
    assert volumes(Vp, Fp) == pytest.approx([4 / 3 * np.pi * 0.04 ** 3], rel=0.05)
    result = transfer_weights(Vb, Fb, Wb, Vp, Fp)
    assert result.flipped_pieces == 0
    assert not result.matched[Vp[:, 0] < 0.155].any()  # its body side faces the body: not a copy


def test_the_same_pad_with_a_hole_is_turned_as_the_vote_says():
    Vb, Fb, Wb = tube_body()
    Vp, Fp = sphere(np.array([0.19, 0.5, 0.0]), 0.04)
    far_side = Vp[Fp].mean(axis=1)[:, 0] > 0.225
    result = transfer_weights(Vb, Fb, Wb, Vp, Fp[~far_side])  # open on the side away from the body
    assert result.flipped_pieces == 1


def test_a_piece_wound_one_way_on_both_sides_of_an_edge_is_not_closed():
    flipped = CUBE_F.copy()
    flipped[0] = flipped[0, ::-1]  # every edge still shared by two faces, one of them run the same way
    assert np.isnan(volumes(CUBE_V, flipped)).all()


def _wound_outwards(V, F):
    """``F``, reversed if its first face (on the outer side) faces the Y axis; (m,3) int array."""
    first = V[F[0]]
    if np.cross(first[1] - first[0], first[2] - first[0]) @ (first.mean(axis=0) * [1.0, 0.0, 1.0]) < 0:
        return F[:, ::-1]
    return F


def _outwards_and_inside_out(V, F):
    """Transfers of a garment wound outwards and inside out, which must agree; both results.

    Only the inside-out one turns a piece; both find the same inner layers and give the
    same weights.
    """
    Vb, Fb, Wb = tube_body()
    outwards = transfer_weights(Vb, Fb, Wb, V, F)
    inside_out = transfer_weights(Vb, Fb, Wb, V, F[:, ::-1])
    assert (outwards.flipped_pieces, inside_out.flipped_pieces) == (0, 1)
    assert np.array_equal(inside_out.inner_layer, outwards.inner_layer)
    assert np.abs(inside_out.weights - outwards.weights).max() < 1e-9
    return outwards, inside_out


def _ring_band(rings, n_around, closed=False):
    """Rings of ``(radius, y)`` joined strip by strip (the last to the first when ``closed``), wound outwards."""
    V = np.vstack([ring(r, y, n_around) for r, y in rings])
    idx = np.arange(len(V)).reshape(-1, n_around)
    strips = len(idx) if closed else len(idx) - 1
    F = np.asarray([f for i in range(strips) for f in ring_strip(idx[i], idx[(i + 1) % len(idx)])], dtype=np.int64)
    return V, _wound_outwards(V, F)


def lined_top(n_around=48, n_rings=20, inner_radius=0.16, outer_radius=(0.18, 0.26), y0=0.2, height=0.6):
    """A loose flared tube with a lining, joined at the hem, open at the top; wound outwards.

    Its lining lies 1 cm off the tube body (within the contact width) and faces it.
    Its outer side flares from 3 cm off the body at the top to 11 cm at the hem:
    beyond D for most of its height, so most points near the body are the lining's.

    Returns
    -------
    V : (n,3) float array
    F : (m,3) int array
    lining : (n,) bool array
    """
    ys = np.linspace(y0 + height, y0, n_rings)
    # One strip of rings: the outer side down, then the lining up.
    V, F = _ring_band(list(zip(np.linspace(*outer_radius, n_rings), ys)) + [(inner_radius, y) for y in ys[::-1]],
                      n_around)
    lining = np.zeros(len(V), dtype=bool)
    lining[n_rings * n_around:] = True
    return V, F, lining


def test_a_lined_top_whose_lining_lies_nearer_the_body_keeps_its_winding():
    Vb, Fb, Wb = tube_body()
    V, F, lining = lined_top()
    result = transfer_weights(Vb, Fb, Wb, V, F)
    assert result.flipped_pieces == 0
    assert result.inner_layer[lining].mean() > 0.8  # the lining is matched as what it is
    assert result.matched[~lining].any() and not result.matched[~lining & (V[:, 1] < 0.4)].any()


def test_a_lined_top_wound_inside_out_is_turned():
    # Inside out its lining, nearest the body, faces away from it like any outer side; its
    # outer side, beyond D, faces the body: the piece is doubtful, the lining is found
    # from the other side and does not vote, and the top turns.
    V, F, lining = lined_top()
    outwards, _ = _outwards_and_inside_out(V, F)
    assert outwards.inner_layer[lining].mean() > 0.8


def test_without_inner_layers_left_out_the_vote_turns_the_lined_top(monkeypatch):
    Vb, Fb, Wb = tube_body()
    V, F, _ = lined_top()
    monkeypatch.setattr(layers, "layered_points",
                        lambda V, F, N, points, body, D: (np.zeros(len(points), bool), np.zeros((len(points), 3))))
    assert transfer_weights(Vb, Fb, Wb, V, F).flipped_pieces == 1


def test_a_garment_wound_inside_out_gets_the_weights_it_gets_wound_outwards():
    # The turned piece's faces turn with its normals: its hem facing is still found as
    # an inner layer, whose test casts rays at faces by the way they face.
    V, F, facing = hemmed_tube()
    outwards, _ = _outwards_and_inside_out(V, F)
    assert outwards.inner_layer[facing].any()


def closed_pad(n_around=48, n_inner=12, n_outer=7, inner_radius=0.155, outer_radius=0.175, y0=0.4, height=0.2):
    """A closed band of two layers round the tube body, like a knee pad; wound outwards.

    Its inner layer (``n_inner`` rings) lies 5 mm off the body and faces it; its outer
    layer (``n_outer`` rings, fewer points) lies 2.5 cm off, within D. So near the body
    more points face it than face away, whichever way the band is wound.

    Returns
    -------
    V : (n,3) float array
    F : (m,3) int array
    inner : (n,) bool array
    """
    V, F = _ring_band([(outer_radius, y) for y in np.linspace(y0 + height, y0, n_outer)]
                      + [(inner_radius, y) for y in np.linspace(y0, y0 + height, n_inner)], n_around, closed=True)
    inner = np.zeros(len(V), dtype=bool)
    inner[n_outer * n_around:] = True
    return V, F, inner


def test_a_pad_of_two_layers_wound_inside_out_is_turned():
    # Inside out, its inner layer faces away from the body and outvotes the outer layer;
    # the inner layer is found from the other side and does not vote, so the pad turns.
    V, F, inner = closed_pad()
    assert volumes(V, F)[0] > 0
    outwards, _ = _outwards_and_inside_out(V, F)
    assert outwards.inner_layer[inner].mean() > 0.8


def _brute_distinct(F):
    seen, kept = set(), []
    for face in F:
        key = frozenset(int(i) for i in face)
        if key not in seen:
            seen.add(key)
            kept.append(face)
    return np.asarray(kept, dtype=np.int64).reshape(-1, 3)


@pytest.mark.parametrize("offset", [0, 2 ** 22])  # one int64 key per face, and the fallback beyond it
def test_distinct_faces_keeps_the_first_of_coincident_faces_like_a_loop(offset):
    rng = np.random.default_rng(7)
    F = rng.integers(0, 12, size=(300, 3)) + offset
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])]
    F = np.vstack([F, F[:40, ::-1], np.roll(F[40:60], 1, axis=1)])  # reversed and rotated repeats
    assert np.array_equal(cleanup.distinct_faces(F), _brute_distinct(F))


@pytest.mark.parametrize("shell", ["shared points", "its own points"])
def test_a_double_sided_garment_gets_the_weights_of_its_one_side(shell):
    Vb, Fb, Wb, Vg, Fg = body_and_garment()
    one_side = transfer_weights(Vb, Fb, Wb, Vg, Fg)
    if shell == "shared points":
        V2, F2 = Vg, np.vstack([Fg, Fg[:, ::-1]])
    else:  # a coincident copy, welded onto the first
        V2, F2 = np.vstack([Vg, Vg]), np.vstack([Fg, Fg[:, ::-1] + len(Vg)])
    both = transfer_weights(Vb, Fb, Wb, V2, F2)
    assert both.matched[:len(Vg)].sum() == one_side.matched.sum() > 0
    assert np.abs(both.weights[:len(Vg)] - one_side.weights).max() < 1e-9
    assert np.abs(both.weights[len(Vg):] - one_side.weights[:len(V2) - len(Vg)]).max(initial=0.0) < 1e-9


def _flat_body():
    """A flat body facing +z, 2 × 2 about the origin; (V, F, W) with 4 joints blended along y."""
    Vb, Fb = flat_grid(n=21, size=2.0, origin=-1.0)
    return Vb, Fb, body_weights(Vb)


def _square_beside(V, F, shift):
    """The square (V, F) and a copy moved by ``shift`` ((3,) array), welded where their points meet; (V, F)."""
    both = np.vstack([V, V + shift])
    welded, inverse = np.unique(np.round(both, 9), axis=0, return_inverse=True)
    return welded, inverse.ravel()[np.vstack([F, F + len(V)])]


def _turned_and_consistent(V, F, second):
    """Transfers of a garment wound outwards and with the faces ``second`` inside out."""
    Vb, Fb, Wb = _flat_body()
    consistent = transfer_weights(Vb, Fb, Wb, V, F)
    mixed = F.copy()
    mixed[second] = F[second, ::-1]
    return consistent, transfer_weights(Vb, Fb, Wb, V, mixed)


def test_a_patch_joined_at_one_point_and_wound_inside_out_is_turned_on_its_own():
    # Two squares welded at one corner (a bowtie point): no edge joins them, so the
    # second one's winding says nothing about the first's. Turned as one piece, one of
    # the two stayed inside out and none of its points matched.
    V, F = flat_grid(n=8, size=0.5, z=0.01, origin=-0.5)
    V, F = _square_beside(V, F, np.array([0.5, 0.5, 0.0]))
    assert cleanup.vertex_components(F, len(V))[1] == 1
    second = np.arange(len(F)) >= len(F) // 2
    consistent, turned = _turned_and_consistent(V, F, second)
    assert (consistent.flipped_pieces, turned.flipped_pieces) == (0, 1)
    assert consistent.matched.all() and turned.matched.all()
    assert np.abs(turned.weights - consistent.weights).max() < 1e-9


def test_a_patch_beyond_an_edge_of_three_faces_is_turned_on_its_own():
    # Two squares side by side with a fin standing on the seam between them (every seam
    # edge has three faces): three patches, of which the second square is inside out.
    V, F = flat_grid(n=8, size=0.5, z=0.01, origin=-0.5)
    V, F = _square_beside(V, F, np.array([0.5, 0.0, 0.0]))
    seam = np.flatnonzero(np.abs(V[:, 0]) < 1e-9)
    seam = seam[np.argsort(V[seam, 1])]
    tips = V[seam] + [0.0, 0.0, 0.2]
    tip = len(V) + np.arange(len(seam))
    fin = [f for a, b, c, d in zip(seam[:-1], seam[1:], tip[:-1], tip[1:]) for f in ([a, b, d], [a, d, c])]
    V, F = np.vstack([V, tips]), np.vstack([F, fin])
    second = (np.arange(len(F)) >= 2 * 49) & (np.arange(len(F)) < 4 * 49)
    assert igl.orientable_patches(F).max() + 1 == 3
    consistent, turned = _turned_and_consistent(V, F, second)
    assert (consistent.flipped_pieces, turned.flipped_pieces) == (0, 1)
    off_the_seam = (V[:, 2] < 0.02) & (np.abs(V[:, 0]) > 1e-9)  # the fin tilts the seam's normals
    assert turned.matched[off_the_seam].all() and np.array_equal(turned.matched, consistent.matched)
    assert np.abs(turned.weights - consistent.weights).max() < 1e-9


def test_a_closed_patch_beside_a_fin_encloses_nothing_and_the_fin_neither():
    # Split into patches at a non-manifold edge, every face on that edge is on an open patch.
    extra = np.vstack([CUBE_V, [[0.5, -1.0, 0.5]]])
    F = np.vstack([CUBE_F, [[0, 1, 8]]])
    patches = igl.orientable_patches(F)
    assert np.isnan(winding.enclosed_volumes(extra, F, patches, np.arange(patches.max() + 1))).all()
