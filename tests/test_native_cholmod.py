"""CHOLMOD called directly against scipy's solve and kvxopt's own API."""

import threading
from concurrent import futures

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from meshes import grid_tube
from usd_skin_transfer.core import cholesky, inpainting
from usd_skin_transfer.core.native import cholmod

pytestmark = pytest.mark.skipif(not cholmod.available(), reason="CHOLMOD from kvxopt not loadable")


def region_system(dirichlet_weight=300.0):
    V, F = grid_tube(16, 12, 1.0, 2.0)
    Q = inpainting.inpainting_operator(V, F, dirichlet_weight)
    unknown = (V[:, 1] > 0.5) & (V[:, 1] < 1.5)
    return V, Q, unknown


def test_factor_solves_many_columns_like_scipy():
    _, Q, unknown = region_system()
    u = np.flatnonzero(unknown)
    A = Q[u][:, u].tocsc()
    B = np.random.default_rng(1).standard_normal((u.size, 9))
    X = cholmod.Factor(A).solve(B)
    assert np.allclose(X, spla.spsolve(A, B), rtol=0, atol=1e-9 * abs(X).max())
    assert np.allclose(cholmod.Factor(A).solve(sp.csc_matrix(B)), X, rtol=0, atol=1e-12)
    assert cholmod.Factor(A).solve(np.zeros((u.size, 0))).shape == (u.size, 0)


def test_only_one_triangle_is_read():
    _, Q, unknown = region_system()
    u = np.flatnonzero(unknown)
    A = Q[u][:, u].tocsr()
    garbage_below = sp.tril(A, -1) * 7.0 + sp.triu(A)  # csr arrays read as csc: its lower part
    B = np.random.default_rng(2).standard_normal((u.size, 3))
    assert np.allclose(cholmod.Factor(garbage_below).solve(B), cholmod.Factor(A).solve(B), atol=1e-12)


def test_indefinite_matrix_raises_and_wrong_shapes_are_refused():
    with pytest.raises(ArithmeticError):
        cholmod.Factor(sp.csr_matrix(np.array([[1.0, 2.0], [2.0, 1.0]])))
    factor = cholmod.Factor(sp.identity(4, format="csr"))
    with pytest.raises(ValueError):
        factor.solve(np.ones((3, 1)))


@pytest.mark.parametrize("solver", ["cholmod", "scipy"])
def test_a_singular_system_is_an_arithmetic_error_with_either_solver(solver):
    # The inpainting factors such a region again with a spring; SuperLU's own error would
    # instead refuse the garment.
    with pytest.raises(ArithmeticError):
        cholesky.factorize(sp.csc_matrix(np.ones((2, 2))), solver)


def test_factorisations_in_threads_agree_with_one_at_a_time():
    _, Q, unknown = region_system()
    u = np.flatnonzero(unknown)
    A = Q[u][:, u]
    B = np.random.default_rng(3).standard_normal((u.size, 4))
    expected = cholmod.Factor(A).solve(B)
    results = [None] * 6

    def work(i):
        results[i] = cholmod.Factor(A * (i + 1)).solve(B) * (i + 1)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(results))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for got in results:
        assert np.allclose(got, expected, rtol=0, atol=1e-10 * abs(expected).max())


@pytest.mark.parametrize("with_prior", [False, True])
def test_inpainting_direct_kvxopt_api_and_scipy_agree(with_prior, monkeypatch):
    V, Q, unknown = region_system()
    rng = np.random.default_rng(4)
    W = sp.csr_matrix(rng.random((len(V), 3)))
    prior = (np.where(V[:, 1] < 0.9, 50.0, 0.0), sp.csr_matrix(W.toarray()[:, ::-1])) if with_prior else None
    # A second region, so the pool has two factorisations in flight.
    unknown = unknown | (V[:, 1] > 1.8)
    monkeypatch.setattr(cholesky, "_PARALLEL_ROWS", 0)
    assert isinstance(cholesky.factor_pool("cholmod", unknown.sum()), futures.ThreadPoolExecutor)
    direct = inpainting.inpaint(Q, W, unknown, "cholmod", prior=prior).toarray()
    splu = inpainting.inpaint(Q, W, unknown, "scipy", prior=prior).toarray()
    monkeypatch.setattr(cholmod, "available", lambda: False)
    assert isinstance(cholesky.factor_pool("cholmod", 10**9), cholesky._Inline)
    api = inpainting.inpaint(Q, W, unknown, "cholmod", prior=prior).toarray()
    assert np.allclose(direct, api, rtol=0, atol=1e-10) and np.allclose(direct, splu, rtol=0, atol=1e-8)
