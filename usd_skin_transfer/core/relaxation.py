"""Relaxing the swept weights: a screened Laplacian over the whole garment.

The Jacobi sweeps blend each point with its ring along the seam between copied and
inpainted weights, weakly near the body and never in contact; a steep blend copied
from the body there (a knee's thigh and calf, a shoulder's upper arm) stays as steep
as the body's own, and the garment tears as the body would. This step solves, over
every point of the garment in a face,

    min Σ_edges c_ij ‖x_i − x_j‖² + Σ_i s_i ‖x_i − w_i‖²,    s_i = m_i / (r_i·D)²,

the cotangent Dirichlet energy (−L) against a spring holding each point to its
swept weights w_i (m_i its vertex area, so neither term changes with the mesh's
resolution). Blends narrower than r_i·D widen toward it; wider ones stay. The reach
r_i is ``relax_reach`` from D off the body and ``relax_contact_reach`` in contact,
its inverse square linear in between as the sweeps ramp in
(:func:`.contact.smoothing_ramp`), so a garment on the body keeps following it. It is
one more inpainting with a pull (:func:`.inpainting.inpaint`): one Cholesky
factorisation of the 1-ring operator, solved for every joint the garment carries.
Its matrix does not depend on the weights, so :class:`Relaxation` factors it as soon
as the garment's Laplacian is known, on a thread of its own beside the inpainting
and the sweeps where CHOLMOD releases the GIL; only the solve waits for the swept
weights.
"""

import numpy as np
import scipy.sparse as sp

from . import cholesky, contact, inpainting
from .rows import dense_rows_as_csr, set_rows


def spring_stiffness(mass, sq_dist, D, reach, contact_reach, width):
    """Per-point spring of the relaxation, ``m_i / (r_i·D)²``.

    Parameters
    ----------
    mass : (n,) float array
        Vertex areas.
    sq_dist : (n,) float array
        Squared distance to the body.
    D : float
    reach, contact_reach : float
        r from D off the body, and within ``width`` × D of it (× D, > 0).
    width : float
        The contact width, as a fraction of D.

    Returns
    -------
    (n,) float array
    """
    in_contact = 1.0 - contact.smoothing_ramp(sq_dist, D, width)
    inverse_square = (1.0 - in_contact) / reach**2 + in_contact / contact_reach**2
    return np.asarray(mass) * inverse_square / (D * D)


def relax(L, W, region, springs, solver="auto", timings=None):
    """The weights of ``region`` relaxed under −L, each row held to its own by its spring.

    Parameters
    ----------
    L : (n,n) csr matrix
        Cotangent Laplacian, negative semi-definite.
    W : (n,J) csr matrix
        Weights after the sweeps (not modified).
    region : (n,) bool array
    springs : (n,) float array
        Positive on the region (:func:`spring_stiffness`).
    solver : str
    timings : dict, optional
        As for :func:`.inpainting.inpaint`.

    Returns
    -------
    (n,J) csr matrix
        ``W`` with the region's rows replaced; rows still sum to 1 (L takes
        constants to zero). Where every cotangent weight is non-negative no weight
        leaves [0, 1] (a maximum principle); elsewhere the influence limit clamps.
    """
    rows = np.flatnonzero(region)
    if rows.size == 0:
        return W
    X = inpainting.inpaint(-L, W, region, solver, timings, prior=(springs, W))
    return set_rows(W, rows, X)


class Relaxation:
    """The relaxation's system over ``region``, factored from the moment it is built.

    Parameters
    ----------
    L : (n,n) csr matrix
        Cotangent Laplacian, negative semi-definite.
    region : (n,) bool array
    springs : (n,) float array
        Positive on the region (:func:`spring_stiffness`).
    solver : str
    """

    def __init__(self, L, region, springs, solver="auto"):
        self.L, self.region, self.springs, self.solver = L, region, springs, solver
        self.rows = np.flatnonzero(region)
        self._pool = cholesky.factor_pool(solver, self.rows.size, workers=1)
        self._factor = self._pool.submit(self._factorize)

    def _factorize(self):
        system = (-self.L)[self.rows][:, self.rows] + sp.diags(self.springs[self.rows])
        try:
            return cholesky.factorize(system, self.solver)
        except ArithmeticError:  # :func:`relax` factors it again with the inpainting's spring
            return None

    def apply(self, W, timings=None):
        """The weights of the region relaxed, as :func:`relax` gives them.

        Parameters
        ----------
        W : (n,J) csr matrix
            Weights after the sweeps (not modified).
        timings : dict, optional
            As for :func:`.inpainting.inpaint`, when the system needs factoring again.

        Returns
        -------
        (n,J) csr matrix
        """
        try:
            solve = self._factor.result()
        finally:
            self._pool.shutdown(wait=False)
        if self.rows.size == 0:
            return W
        if solve is None:
            return relax(self.L, W, self.region, self.springs, self.solver, timings)
        W = sp.csr_matrix(W)
        rhs = sp.diags(self.springs[self.rows]) @ W[self.rows]  # each row's spring toward its own weights
        outside = np.flatnonzero(~self.region)
        if outside.size:  # and the pull of the rows held outside (L is symmetric: their rows are cheaper to cut)
            rhs = rhs + self.L[outside][:, self.rows].T @ W[outside]
        rhs = sp.csc_matrix(rhs)
        rhs.eliminate_zeros()
        active = np.flatnonzero(np.diff(rhs.indptr))
        return set_rows(W, self.rows, dense_rows_as_csr(solve(rhs[:, active]), active, W.shape[1]))


__all__ = ["Relaxation", "relax", "spring_stiffness"]
