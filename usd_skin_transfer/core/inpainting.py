"""Weight inpainting: minimise trace(WᵀQW) with matched rows fixed.

Q = −λ·L + L M̃⁻¹ L with the cotangent Laplacian L (negative semi-definite) and
the lumped Voronoi mass M̃ = M / A normalised by the garment's total area A (both
from :mod:`.laplacian`).
L is dimensionless on a surface and M̃ is unit-free, so the energy, and with it
every weight, is the same in centimetres and in metres; λ (``dirichlet_weight``)
sets the balance between the Dirichlet and the bi-Laplacian term. For a garment
of about 1 m² in metres this is exactly the paper's Q with the factor λ on −L.

Only the unknown rows are assembled and factored, one sparse Cholesky per
connected unknown region, solved only for the joints that are non-zero on the
region's boundary (a zero right-hand side has the zero solution).
"""

import logging
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph

from ..settings import TOLERANCES
from . import cholesky, cleanup, laplacian
from .rows import dense_rows_as_csr

log = logging.getLogger(__name__)

# Regions smaller than this are batched into one factorisation: a factorisation
# has a fixed cost that dominates for the many tiny regions of folds and patches.
_BATCH_REGION_SIZE = 256
class InpaintingOperator:
    """The unit-free quadratic form Q = −λL + L M̃⁻¹ L, assembled row by row.

    Only the unknown rows of Q are ever needed (Q_uu and Q_uk), so the full
    n×n product is never formed; a row block equals the same rows of the full
    product to rounding (the same products, summed in column order).

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int array
    dirichlet_weight : float
        λ, the weight of the Dirichlet term.

    Attributes
    ----------
    mass : (n,) float64 array
        The lumped Voronoi areas, in the garment's units squared.
    """

    def __init__(self, V, F, dirichlet_weight):
        self.L, self.mass = laplacian.laplacian_and_mass(V, F)
        self.normalised_inverse = self.mass.sum() / self.mass  # (n,), the diagonal of M̃⁻¹
        self.dirichlet_weight = dirichlet_weight
        self.shape = self.L.shape

    def rows(self, idx):
        """Rows ``idx`` ((r,) int array) of Q as an (r,n) csr matrix."""
        # Q = L (M̃⁻¹L − λI): one sparse product, no subtraction pass over its result.
        return (self.L[idx] @ self._right_factor()).tocsr()

    def _right_factor(self):
        """M̃⁻¹L − λI as csr: L's rows scaled in place of a diagonal product."""
        L = self.L
        rows = np.repeat(np.arange(L.shape[0]), np.diff(L.indptr))
        data = L.data * self.normalised_inverse[rows]
        diagonal = np.flatnonzero(L.indices == rows)
        if self.dirichlet_weight and diagonal.size < np.count_nonzero(np.diff(L.indptr)):
            return sp.csr_matrix((data, L.indices, L.indptr), shape=L.shape) - self.dirichlet_weight * sp.identity(
                L.shape[0], format="csr")
        data[diagonal] -= self.dirichlet_weight  # a row with no entries has no column in L either
        return sp.csr_matrix((data, L.indices, L.indptr), shape=L.shape)


def inpainting_operator(V, F, dirichlet_weight):
    """Assemble the full unit-free quadratic form Q = −λL + L M̃⁻¹ L.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int array
    dirichlet_weight : float
        λ, the weight of the Dirichlet term.

    Returns
    -------
    Q : (n,n) scipy.sparse.csr_matrix
        Symmetric positive semi-definite; constants are in its null space.
        :class:`InpaintingOperator` gives the same rows without the full product.
    """
    return InpaintingOperator(V, F, dirichlet_weight).rows(np.arange(V.shape[0]))


def _region_positions(Q_uu):
    """Components of the (u,u) graph as ascending positions, small ones batched."""
    _, labels = csgraph.connected_components(Q_uu, directed=False)
    groups = cleanup.piece_members(labels)
    big = [g for g in groups if g.size >= _BATCH_REGION_SIZE]
    small = [g for g in groups if g.size < _BATCH_REGION_SIZE]
    if small:
        big.append(np.sort(np.concatenate(small)))
    return big


def inpaint(Q, known_weights, unknown, solver="auto", timings=None, prior=None, targets=None):
    """Inpaint the unknown rows: Q_uu X = −Q_uk W_k, per region, active joints only.

    With a ``prior``, row i also pays p_i·|x_i − c_i|² over the joints active on
    its region's boundary: (Q_uu + diag(p)) X = −Q_uk W_k + diag(p) C, still one
    Cholesky factorisation per region.

    Parameters
    ----------
    Q : (n,n) scipy.sparse.csr_matrix or InpaintingOperator
        The inpainting operator (with the operator only the unknown rows are built).
    known_weights : (n,J) scipy.sparse.csr_matrix
        Weights of the known rows; unknown rows are ignored.
    unknown : (n,) bool array
        Rows to solve for. Every region must touch a known row.
    solver : str
    timings : dict, optional
        Accumulates seconds under ``"laplacian"`` (the unknown rows of Q),
        ``"factorization"`` (waiting for the factorisations, which run beside
        the right-hand sides where the backend allows) and ``"solve"``
        (right-hand sides, solves, scatter).
    prior : tuple, optional
        ``(p, C)``: (n,) non-negative strengths and (n,J) csr target weights.
    targets : (n,J) csr matrix, optional
        Weights a region whose system a float cannot factor is held toward, weakly
        (:func:`_shifted`); by default the prior's targets, else none (toward zero).

    Returns
    -------
    X : (u,J) scipy.sparse.csr_matrix
        Solved weights of the unknown rows, in ``np.flatnonzero(unknown)`` order.
    """
    timings = {} if timings is None else timings
    targets = prior[1] if targets is None and prior is not None else targets
    clock = _Clock(timings)
    n, n_joints = known_weights.shape
    unknown_idx = np.flatnonzero(unknown)
    Q_u = Q.rows(unknown_idx) if isinstance(Q, InpaintingOperator) else sp.csr_matrix(Q)[unknown_idx]
    known_only = sp.diags((~unknown).astype(np.float64)) @ known_weights
    regions = _region_positions(Q_u[:, unknown_idx]) if unknown_idx.size else []
    clock.lap("laplacian")
    blocks, placed = [], []
    with cholesky.factor_pool(solver, unknown_idx.size) as pool:
        # Largest region first: its factorisation is the critical path, and the
        # other regions' right-hand sides are built while it runs.
        pending = []
        for positions in sorted(regions, key=len, reverse=True):
            system, rhs, active = _region_system(Q_u[positions], unknown_idx[positions], known_only, prior)
            clock.lap("solve")
            if active.size:
                pending.append((positions, active, rhs, pool.submit(cholesky.factorize, system, solver)))
                clock.lap("factorization")  # inline: the factorisation itself; pooled: nothing yet
            del system  # only its factorisation needs it (at 1M, 100 MiB of the peak)
        for positions, active, rhs, factor in pending:
            try:
                solve = factor.result()
            except ArithmeticError:  # built again: keeping every region's system would raise the peak
                system, rhs, _ = _region_system(Q_u[positions], unknown_idx[positions], known_only, prior)
                solve, rhs, active = _shifted(system, rhs, unknown_idx[positions], targets, solver)
            clock.lap("factorization")
            blocks.append(dense_rows_as_csr(solve(rhs[:, active]), active, n_joints))
            placed.append(positions)
            clock.lap("solve")
    X = sp.csr_matrix((unknown_idx.size, n_joints))
    if blocks:  # every row is in one region: rows of the stacked blocks, back in position order
        solved = np.zeros(unknown_idx.size, dtype=bool)
        order = np.concatenate(placed)
        solved[order] = True
        stacked = sp.vstack(blocks + [sp.csr_matrix((np.count_nonzero(~solved), n_joints))], format="csr")
        where = np.empty(unknown_idx.size, dtype=np.int64)
        where[np.concatenate([order, np.flatnonzero(~solved)])] = np.arange(unknown_idx.size)
        X = stacked[where]
    return X


def _shifted(system, rhs, rows, targets, solver):
    """The region factored again with a spring of ``TOLERANCES.factor_shift`` × its own diagonal.

    The system is positive definite, but where a stiff cluster of points (a fan of needles
    1e-8 wide) hangs on the rest by weak edges, its rows span more digits than a float
    holds and the factorisation meets a negative pivot. The spring, relative to each row's
    own diagonal, pulls toward ``targets`` (rows summing to 1), so the solution moves by
    about that share where the system is well posed, and is held to the targets only
    along the directions a float could not resolve.

    Returns
    -------
    solve : callable
    rhs : (r,J) csc matrix
    active : (a,) int array
    """
    spring = TOLERANCES.factor_shift * system.diagonal()
    log.warning("a region of %d points could not be factored as it is (look for fans of needle triangles); "
                "it is factored with a spring of %g of its diagonal", len(rows), TOLERANCES.factor_shift)
    pull = sp.diags(spring)
    rhs = sp.csc_matrix(rhs + pull @ targets[rows]) if targets is not None else rhs
    rhs.eliminate_zeros()
    active = np.flatnonzero(np.diff(rhs.indptr))
    return cholesky.factorize(system + pull, solver), rhs, active


def _region_system(Q_r, rows, known_only, prior):
    """System, right-hand side (csc) and the joints non-zero on the boundary of one region."""
    system, rhs = Q_r[:, rows], sp.csc_matrix(-(Q_r @ known_only))
    if prior is not None and prior[0][rows].any():
        # The pull brings its targets' joints into the solve: a piece anchored by a
        # few points is pulled toward every body part it lies on, not only theirs.
        pull = sp.diags(prior[0][rows])
        system, rhs = system + pull, sp.csc_matrix(rhs + pull @ prior[1][rows])
    rhs.eliminate_zeros()
    active = np.flatnonzero(np.diff(rhs.indptr))
    return system, rhs, active


class _Clock:
    """Adds the time since the previous lap to ``timings[name]``."""

    def __init__(self, timings):
        self.timings, self.last = timings, time.perf_counter()

    def lap(self, name):
        now = time.perf_counter()
        self.timings[name] = self.timings.get(name, 0.0) + now - self.last
        self.last = now
