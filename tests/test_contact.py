"""How contact with the body shapes the pull and the smoothing (core.contact)."""

import numpy as np
import pytest

from usd_skin_transfer import TransferSettings
from usd_skin_transfer.core.contact import contact, pull_weight, smoothing_ramp
from usd_skin_transfer.errors import SettingsError

D, WIDTH = 2.0, 0.5
DISTANCES = np.linspace(0.0, 5.0 * D, 501)


def test_contact_is_one_on_the_body_falls_and_is_zero_from_D():
    c = contact(DISTANCES**2, D, WIDTH)
    assert c[0] == pytest.approx(1.0)
    assert np.all(np.diff(c) <= 0)
    assert np.all(c[DISTANCES >= D] == 0) and np.all(c[DISTANCES < D] > 0)


def test_within_D_every_point_is_pulled_by_its_contact_whatever_its_normal():
    within = DISTANCES <= D
    for angle_ok in (True, False):
        share = pull_weight(DISTANCES**2, np.full(DISTANCES.shape, angle_ok), D, WIDTH, reach=2.0)
        assert np.array_equal(share[within], contact(DISTANCES[within] ** 2, D, WIDTH))


def test_beyond_D_only_points_whose_normals_agree_are_pulled_as_if_reach_times_closer():
    beyond = DISTANCES > D
    agree = pull_weight(DISTANCES**2, np.ones(DISTANCES.shape, bool), D, WIDTH, reach=2.0)
    disagree = pull_weight(DISTANCES**2, np.zeros(DISTANCES.shape, bool), D, WIDTH, reach=2.0)
    assert np.all(disagree[beyond] == 0)
    assert np.allclose(agree[beyond], contact((DISTANCES[beyond] / 2.0) ** 2, D, WIDTH))
    assert np.all(agree[(DISTANCES > D) & (DISTANCES < 2 * D)] > 0)
    assert np.all(agree[DISTANCES >= 2 * D] == 0)


def test_a_reach_of_one_stops_the_pull_at_D():
    share = pull_weight(DISTANCES**2, np.ones(DISTANCES.shape, bool), D, WIDTH, reach=1.0)
    assert np.array_equal(share, contact(DISTANCES**2, D, WIDTH))


def test_the_smoothing_ramp_leaves_contact_alone_and_is_full_from_D():
    ramp = smoothing_ramp(DISTANCES**2, D, WIDTH)
    assert np.all(ramp[DISTANCES <= WIDTH * D] == 0)
    assert np.all(ramp[DISTANCES >= D] == 1)
    inside = (DISTANCES > WIDTH * D) & (DISTANCES < D)
    assert np.allclose(ramp[inside], (DISTANCES[inside] / D - WIDTH) / (1 - WIDTH))


@pytest.mark.parametrize("reach", [0.5, float("inf"), float("nan")])
def test_a_pull_reach_below_one_or_not_finite_is_refused(reach):
    with pytest.raises(SettingsError, match="pull_reach"):
        TransferSettings(pull_reach=reach)
