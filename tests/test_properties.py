"""Property test: perturbed garments keep valid weights; scale, rigid motion and renumbering change nothing."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from meshes import body_weights, grid_tube, rotation
from usd_skin_transfer import transfer_weights

BODY_V, BODY_F = grid_tube(24, 24, 0.15, 1.0)
BODY_W = body_weights(BODY_V)
GARMENT_V, GARMENT_F = grid_tube(24, 16, 0.16, 0.7, flare=0.15, y0=0.15)


def perturbed_garment(seed, flip_fraction, drop_fraction, duplicates):
    """The garment with faces flipped, dropped and points duplicated at random, (V, F)."""
    rng = np.random.default_rng(seed)
    F = GARMENT_F.copy()
    flip = rng.random(len(F)) < flip_fraction
    F[flip] = F[flip, ::-1]
    F = F[rng.random(len(F)) >= drop_fraction]
    dup = rng.choice(len(GARMENT_V), duplicates)
    return np.vstack([GARMENT_V, GARMENT_V[dup]]), F


def perturbed(data):
    """:func:`perturbed_garment` of drawn values."""
    return perturbed_garment(data.draw(st.integers(0, 2**32 - 1), label="seed"),
                             data.draw(st.floats(0, 1), label="flip fraction"),
                             data.draw(st.floats(0, 0.3), label="drop fraction"),
                             data.draw(st.integers(0, 20), label="duplicates"))


def moved_weights(V, F, R, t, scale):
    """Weights of the garment and the body moved rigidly and scaled together, (n,J)."""
    return transfer_weights((BODY_V @ R.T + t) * scale, BODY_F, BODY_W, (V @ R.T + t) * scale, F).weights


def assert_valid(W, n, K):
    assert W.shape[0] == n and np.all(np.isfinite(W)) and W.min() >= 0
    assert np.allclose(W.sum(axis=1), 1, atol=1e-9)
    assert (W > 0).sum(axis=1).max() <= K


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_perturbed_garments_stay_valid_and_invariant(data):
    V, F = perturbed(data)
    scale = data.draw(st.floats(1e-3, 1e3), label="scale")
    axis = data.draw(st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda a: np.linalg.norm(a) > 0.1), label="axis")
    R = rotation(axis, data.draw(st.floats(0, 360), label="angle"))
    t = np.array(data.draw(st.tuples(*[st.floats(-10, 10)] * 3), label="translation"))
    base = transfer_weights(BODY_V, BODY_F, BODY_W, V, F)
    assert_valid(base.weights, len(V), base.max_influences)
    assert np.abs(moved_weights(V, F, R, t, scale) - base.weights).max() < 1e-6
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1), label="renumbering"))
    points = rng.permutation(len(V))
    new_id = np.argsort(points)
    # Points renumbered, each face's corners rotated; the faces keep their order, which decides
    # the relative winding of patches joined only at a vertex (orientation.oriented_faces).
    renumbered = transfer_weights(BODY_V, BODY_F, BODY_W, V[points], np.roll(new_id[F], 1, axis=1))
    assert np.abs(renumbered.weights[new_id] - base.weights).max() < 1e-9



# Rigid motions random runs found to change the weights, each (garment, axis, angle, translation, scale).
FOUND = {
    # A patch whose one near point's normal is at a right angle to the body voted -5e-15
    # as it lay and +1e-13 rotated 1°: it was turned in one and not the other.
    "patch_at_a_right_angle": ((7656472, 0.21883527495367844, 0.2566732467487908, 1),
                               (0.15391162012473614, 0.0, -0.20719291316173138), 1.0,
                               (0.0, -5.099744826658593, -6.2908619892409945), 629.7710155826102),
    # A piece of four points with no match copies the nearest weighted points, two of them
    # equidistant on the grid: the k-d tree picked one as it lay and the other moved.
    "equidistant_nearest_part": ((2720715156, 0.9480010778171196, 0.27077651349121296, 5),
                                 (-0.058239813093293735, -0.24591290204992755, -0.5408318477755625),
                                 326.021171855724, (3.122026676600658, -3.319844835387819, 6.075504843089988),
                                 0.08974623122597594),
    # A patch whose near points face the body and away from it by the same cosines voted
    # -2e-16 as it lay and +4e-15 moved.
    "cancelling_votes": ((674991159, 0.7022698767677507, 0.28540701560050824, 16),
                         (0.09601612234712853, 0.6168952259949771, -0.44972545286051013), 303.01759327132805,
                         (-2.1134160746284225, 9.405342258491096, -5.561408331504749), 108.43842475661363),
}


@pytest.mark.parametrize("name", FOUND)
def test_rigid_motions_found_to_change_weights_no_longer_do(name):
    garment, axis, angle, t, scale = FOUND[name]
    V, F = perturbed_garment(*garment)
    base = transfer_weights(BODY_V, BODY_F, BODY_W, V, F)
    assert np.abs(moved_weights(V, F, rotation(axis, angle), np.array(t), scale) - base.weights).max() < 1e-6
