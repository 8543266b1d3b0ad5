"""Relaxing the swept weights under the Dirichlet energy (core.relaxation)."""

import numpy as np
import pytest
import scipy.sparse as sp

from meshes import flat_grid
from usd_skin_transfer import TransferSettings, transfer_weights
from usd_skin_transfer.core import cholesky, laplacian
from usd_skin_transfer.core.relaxation import Relaxation, relax, spring_stiffness
from usd_skin_transfer.errors import SettingsError


def grid(n, size=1.0):
    """:func:`meshes.flat_grid` centred on the origin."""
    return flat_grid(n, size, origin=-size / 2)


def random_weights(n, J, seed=0):
    W = np.random.default_rng(seed).random((n, J))
    return W / W.sum(axis=1, keepdims=True)


def screened_solve(L, W, region, springs):
    """The relaxation solved densely: (−L + S) X = S W on the region, the other rows held."""
    A = -L.toarray()
    r, k = np.flatnonzero(region), np.flatnonzero(~region)
    expected = W.copy()
    expected[r] = np.linalg.solve(A[np.ix_(r, r)] + np.diag(springs[r]),
                                  springs[r, None] * W[r] - A[np.ix_(r, k)] @ W[k])
    return expected


def test_relaxing_a_region_equals_the_dense_screened_solve():
    V, F = grid(9)
    L, _ = laplacian.laplacian_and_mass(V, F)
    W = random_weights(len(V), 3)
    region = np.hypot(V[:, 0], V[:, 1]) < 0.3
    springs = np.linspace(1.0, 50.0, len(V))
    expected = screened_solve(L, W, region, springs)
    got = relax(L, sp.csr_matrix(W), region, springs).toarray()
    assert np.allclose(got, expected, atol=1e-9)
    assert np.allclose(got.sum(axis=1), 1.0)             # L takes constants to zero
    assert got.min() >= 0.0 and got.max() <= 1.0          # right triangles: a maximum principle holds
    assert np.array_equal(got[~region], W[~region])


def two_sheets():
    """Two grids side by side as one mesh (two pieces), their Laplacian and random weights."""
    V, F = grid(9)
    first = len(V)
    V, F = np.vstack([V, V + [2.0, 0.0, 0.0]]), np.vstack([F, F + first])
    L, _ = laplacian.laplacian_and_mass(V, F)
    W = random_weights(len(V), 4, seed=1)
    W[:first, 3] = 0.0                                    # the first piece carries one joint fewer
    return V, L, W / W.sum(axis=1, keepdims=True)


@pytest.mark.parametrize("solver", ["auto", "scipy"])
@pytest.mark.parametrize("threaded", [False, True])
def test_the_relaxation_factored_ahead_gives_the_dense_screened_solve(monkeypatch, solver, threaded):
    if threaded:  # the thread beside the inpainting, which only large garments get
        monkeypatch.setattr(cholesky, "_PARALLEL_ROWS", 0)
    V, L, W = two_sheets()
    springs = np.linspace(1.0, 50.0, len(V))
    for region in (np.ones(len(V), bool), np.hypot(V[:, 0] - 2.0, V[:, 1]) < 0.3):   # whole pieces, a patch
        expected = screened_solve(L, W, region, springs)
        got = Relaxation(L, region, springs, solver).apply(sp.csr_matrix(W)).toarray()
        assert np.allclose(got, expected, atol=1e-9)
        assert np.allclose(got, relax(L, sp.csr_matrix(W), region, springs, solver).toarray(), atol=1e-12)


def test_a_system_a_float_cannot_factor_ahead_is_relaxed_as_before(monkeypatch):
    V, L, W = two_sheets()
    springs = np.linspace(1.0, 50.0, len(V))
    factorize, calls = cholesky.factorize, []

    def breaks_once(A, solver="auto"):
        calls.append(A.shape)
        if len(calls) == 1:
            raise ArithmeticError("a pivot not positive")
        return factorize(A, solver)

    monkeypatch.setattr(cholesky, "factorize", breaks_once)
    region = np.ones(len(V), bool)
    got = Relaxation(L, region, springs).apply(sp.csr_matrix(W)).toarray()
    assert len(calls) > 1                                 # factored again, the inpainting's way
    assert np.allclose(got, screened_solve(L, W, region, springs), atol=1e-9)


def test_weights_the_energy_cannot_lower_stay_as_they_are():
    V, F = grid(9)
    L, _ = laplacian.laplacian_and_mass(V, F)
    constant = np.tile([0.25, 0.75], (len(V), 1))
    got = relax(L, sp.csr_matrix(constant), V[:, 0] > 0, np.ones(len(V)))
    assert np.allclose(got.toarray(), constant)


def test_the_reach_is_the_contact_reach_in_contact_and_the_full_reach_from_D():
    D, width = 2.0, 0.5
    distances = np.array([0.0, width * D, 0.75 * D, D, 3 * D])
    s = spring_stiffness(np.ones(5), distances**2, D, 1.0, 0.1, width)
    assert s[0] == pytest.approx(1 / (0.1 * D) ** 2) and s[1] == pytest.approx(s[0])
    assert s[3] == pytest.approx(1 / D**2) and s[4] == pytest.approx(s[3])
    assert s[1] > s[2] > s[3]


def test_a_blend_narrower_than_the_reach_widens_and_points_in_contact_move_far_less():
    V, F = grid(41)
    L, mass = laplacian.laplacian_and_mass(V, F)
    D = 0.1
    step = np.clip(V[:, 1] / 0.025 + 0.5, 0.0, 1.0)       # a blend a quarter of D wide, across y = 0
    W = sp.csr_matrix(np.column_stack([1 - step, step]))
    in_contact = V[:, 0] < 0
    springs = spring_stiffness(mass, np.where(in_contact, 0.0, D * D), D, 1.0, 0.1, 0.5)
    X = relax(L, W, np.ones(len(V), bool), springs).toarray()
    change = np.abs(X - W.toarray()).sum(axis=1)
    blend = np.abs(V[:, 1]) < 0.05
    off, on = blend & (V[:, 0] > 0.15), blend & (V[:, 0] < -0.15)   # clear of the line between the halves
    assert change[off].mean() > 0.05                        # the blend widens where the reach is D
    assert change[on].mean() < 0.2 * change[off].mean()     # and stays near the body's in contact


def lifted_sheet():
    """A flat body with a sharp blend at x = 0 and a finer sheet 0.75 D above it whose band
    0.03 < x < 0.09 rises beyond D (inpainted)."""
    Vb, Fb = grid(61, size=1.2)
    step = np.clip(Vb[:, 0] / 0.02 + 0.5, 0.05, 0.95)     # two influences everywhere, so K is 2
    Vg, Fg = grid(41, size=0.8)
    D = 0.05 * np.linalg.norm(np.ptp(Vg, axis=0))
    Vg[:, 2] = 0.75 * D
    Vg[(Vg[:, 0] > 0.03) & (Vg[:, 0] < 0.09), 2] = 2.5 * D
    return (Vb, Fb, np.column_stack([1 - step, step])), (Vg, Fg)


def test_the_transfer_relaxes_when_asked_and_rows_still_sum_to_one():
    body, (Vg, Fg) = lifted_sheet()
    off = transfer_weights(*body, Vg, Fg)                   # the default: no relaxation
    on = transfer_weights(*body, Vg, Fg, TransferSettings(relax_reach=1.0))
    assert "relaxation" in on.timings and "relaxation" not in off.timings
    change = np.abs(on.weights_csr - off.weights_csr).toarray().sum(axis=1)
    assert change.max() > 1e-3
    assert np.allclose(on.weights_csr.sum(axis=1), 1.0) and on.weights_csr.min() >= 0.0
    assert np.diff(on.weights_csr.indptr).max() <= on.max_influences


@pytest.mark.parametrize("changes, field", [({"relax_reach": -1.0}, "relax_reach"),
                                            ({"relax_reach": float("inf")}, "relax_reach"),
                                            ({"relax_contact_reach": 0.0}, "relax_contact_reach"),
                                            ({"relax_reach": 1.0, "relax_contact_reach": 2.0}, "relax_contact_reach")])
def test_a_negative_reach_or_a_contact_reach_beyond_the_reach_is_refused(changes, field):
    with pytest.raises(SettingsError, match=field):
        TransferSettings(**changes)
