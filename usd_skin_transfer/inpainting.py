"""Weight inpainting: minimise trace(WᵀQW) with matched rows fixed.

Q = −λ·L + L M̃⁻¹ L with the cotangent Laplacian L (negative semi-definite) and
the lumped Voronoi mass M̃ = M / A normalised by the garment's total area A.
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
import scipy.sparse.linalg as spla

from .settings import TOLERANCES

log = logging.getLogger(__name__)

try:  # CHOLMOD (supernodal, BLAS-3) ships inside the kvxopt wheels.
    from kvxopt import cholmod as _cholmod, matrix as _kv_matrix, spmatrix as _kv_spmatrix
except ImportError:  # pragma: no cover - exercised only where kvxopt is missing
    _cholmod = None

# Regions smaller than this are batched into one factorisation: a factorisation
# has a fixed cost that dominates for the many tiny regions of folds and patches.
_BATCH_REGION_SIZE = 256


def _corner_cotangents(V, F):
    """Cotangent of each triangle corner, clamped so slivers stay finite.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int array

    Returns
    -------
    cot : (m,3) float64 array
        ``cot[f, i]`` is the cotangent of the angle at corner ``i`` of face ``f``.
    double_area : (m,) float64 array
        Twice the triangle areas.
    """
    cot, double_area, _ = _triangle_terms(V, F)
    return cot.T, double_area


def _triangle_terms(V, F):
    """Corner cotangents (3,m), twice the areas (m,) and squared edges (3,m).

    ``sq[i]`` is the edge opposite corner ``i``. Coordinates are gathered corner
    by corner into contiguous (m,) rows: the same arithmetic as on ``V[F]``
    (m,3,3), without its strided length-3 reductions.
    """
    corner = [[np.ascontiguousarray(V[:, d])[F[:, i]] for d in range(3)] for i in range(3)]

    def diff(i, j):  # corner i minus corner j, per coordinate
        return [corner[i][d] - corner[j][d] for d in range(3)]

    a, b = diff(1, 0), diff(2, 0)
    cross = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    double_area = np.sqrt(cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2])
    sq = np.empty((3, len(F)))
    for i in range(3):
        e = diff((i + 2) % 3, (i + 1) % 3)
        sq[i] = e[0] ** 2 + e[1] ** 2 + e[2] ** 2
    # Floor the area by the edge lengths so a zero-area triangle gives a large
    # but finite cotangent instead of inf/NaN (the paper's code breaks there).
    floor = np.maximum(np.maximum(sq[0], sq[1]), sq[2]) / TOLERANCES.max_cotangent
    safe_area = np.maximum(double_area, np.maximum(floor, np.finfo(float).tiny))
    cot = np.empty((3, len(F)))
    for i in range(3):
        a, b = diff((i + 1) % 3, i), diff((i + 2) % 3, i)
        # (x + z) + y: the pairing np.einsum used for this before (bit-identical here).
        cot[i] = ((a[0] * b[0] + a[2] * b[2]) + a[1] * b[1]) / safe_area
    np.clip(cot, -TOLERANCES.max_cotangent, TOLERANCES.max_cotangent, out=cot)
    return cot, double_area, sq


def cotangent_laplacian(V, F):
    """Cotangent Laplacian, negative semi-definite, robust to degenerate triangles.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int array

    Returns
    -------
    L : (n,n) scipy.sparse.csr_matrix
        ``L[i,j] = ½ Σ cot`` of the angles opposite edge ij; rows sum to zero.
    """
    return _laplacian(F, _triangle_terms(V, F)[0], V.shape[0])


def _laplacian(F, cot, n):
    """L from the (3,m) corner cotangents; corner i is opposite the edge (i+1, i+2)."""
    rows = np.concatenate([F[:, (i + 1) % 3] for i in range(3)])
    cols = np.concatenate([F[:, (i + 2) % 3] for i in range(3)])
    vals = 0.5 * cot.ravel()
    off = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    off = off + off.T
    return (off - sp.diags(np.asarray(off.sum(axis=1)).ravel())).tocsr()


def voronoi_mass(V, F):
    """Lumped mixed-Voronoi vertex areas (Meyer et al. 2003), floored to stay positive.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int array

    Returns
    -------
    mass : (n,) float64 array
        Area associated with each vertex; vertices in no face get the floor.
    """
    return _voronoi(F, *_triangle_terms(V, F), V.shape[0])


def _voronoi(F, cot, double_area, sq, n):
    """Mass from the (3,m) cotangents, (m,) double areas and (3,m) squared edges."""
    area = 0.5 * double_area
    # Voronoi area of corner i: edges ij and ik weighted by the opposite cotangents.
    voronoi = np.stack([(sq[(i + 2) % 3] * cot[(i + 2) % 3] + sq[(i + 1) % 3] * cot[(i + 1) % 3]) / 8.0
                        for i in range(3)], axis=1)
    obtuse = (cot < 0).T
    per_corner = np.where(obtuse.any(axis=1)[:, None], np.where(obtuse, area[:, None] / 2.0, area[:, None] / 4.0),
                          voronoi)
    mass = np.bincount(F.ravel(), weights=per_corner.ravel(), minlength=n)
    positive = mass[mass > 0]
    floor = TOLERANCES.mass_floor * (positive.mean() if positive.size else 1.0)
    return np.maximum(mass, floor)


class InpaintingOperator:
    """The unit-free quadratic form Q = −λL + L M̃⁻¹ L, assembled row by row.

    Only the unknown rows of Q are ever needed (Q_uu and Q_uk), so the full
    n×n product is never formed; a row block equals the same rows of the full Q
    bit for bit (same products, same summation order).

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int array
    dirichlet_weight : float
        λ, the weight of the Dirichlet term.
    """

    def __init__(self, V, F, dirichlet_weight):
        terms = _triangle_terms(V, F)  # shared by L and M
        self.L = _laplacian(F, terms[0], V.shape[0])
        mass = _voronoi(F, *terms, V.shape[0])
        self.normalised_inverse = sp.diags(mass.sum() / mass)
        self.dirichlet_weight = dirichlet_weight
        self.shape = self.L.shape

    def rows(self, idx):
        """Rows ``idx`` ((r,) int array) of Q as an (r,n) csr matrix."""
        L_rows = self.L[idx]
        Q = L_rows @ self.normalised_inverse @ self.L
        if self.dirichlet_weight:
            Q = Q - self.dirichlet_weight * L_rows
        return Q.tocsr()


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
    count, labels = csgraph.connected_components(Q_uu, directed=False)
    order = np.argsort(labels, kind="stable")
    groups = np.split(order, np.flatnonzero(np.diff(labels[order])) + 1)
    big = [g for g in groups if g.size >= _BATCH_REGION_SIZE]
    small = [g for g in groups if g.size < _BATCH_REGION_SIZE]
    if small:
        big.append(np.sort(np.concatenate(small)))
    return big


def cholmod_available():
    """True when the CHOLMOD backend (kvxopt) can be used."""
    return _cholmod is not None


def factorize(A, solver="auto"):
    """Factor a symmetric positive definite sparse matrix.

    Parameters
    ----------
    A : (r,r) scipy.sparse matrix
    solver : str
        ``"cholmod"``, ``"scipy"`` or ``"auto"`` (CHOLMOD when installed).

    Returns
    -------
    solve : callable
        ``solve(B)`` with B an (r,k) scipy.sparse matrix or array, returns the
        (r,k) float64 array X with A X = B.
    """
    if solver == "auto":
        solver = "cholmod" if _cholmod is not None else "scipy"
    if solver == "cholmod":
        if _cholmod is None:
            raise RuntimeError("solver 'cholmod' needs kvxopt (pip install kvxopt)")
        return _factor_cholmod(A)
    lu = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", options={"SymmetricMode": True})
    return lambda B: lu.solve(B.toarray() if sp.issparse(B) else np.asarray(B, dtype=np.float64))


def _kv_sparse(M):
    M = sp.coo_matrix(M)
    return _kv_spmatrix(M.data, M.row.astype(np.int64), M.col.astype(np.int64), M.shape)


def _kv_lower(A):
    """Lower triangle of csr ``A`` for CHOLMOD, read off the rows (no tril copy)."""
    A = sp.csr_matrix(A)
    rows = np.repeat(np.arange(A.shape[0], dtype=np.int64), np.diff(A.indptr))
    keep = A.indices <= rows
    return _kv_spmatrix(A.data[keep], rows[keep], A.indices[keep].astype(np.int64), A.shape)


def _factor_cholmod(A):
    S = _kv_lower(A)
    _cholmod.options["supernodal"] = 2
    factor = _cholmod.symbolic(S)
    _cholmod.numeric(S, factor)

    def solve(B):
        if not sp.issparse(B):
            rhs = _kv_matrix(np.asfortranarray(B, dtype=np.float64))
            _cholmod.solve(factor, rhs)
            return np.array(rhs)
        # kvxopt's dense solve loops over the columns (one pass over L each);
        # CHOLMOD's sparse solve takes them in blocks, and B is sparse anyway.
        colptr, rowind, values = (np.asarray(a).ravel() for a in _cholmod.spsolve(factor, _kv_sparse(B)).CCS)
        return sp.csc_matrix((values, rowind, colptr), shape=B.shape).toarray()

    return solve


def inpaint(Q, known_weights, unknown, solver="auto", timings=None):
    """Inpaint the unknown rows: Q_uu X = −Q_uk W_k, per region, active joints only.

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
        ``"factorization"`` and ``"solve"`` (right-hand sides, solves, scatter).

    Returns
    -------
    X : (u,J) scipy.sparse.csr_matrix
        Solved weights of the unknown rows, in ``np.flatnonzero(unknown)`` order.
    """
    timings = {} if timings is None else timings
    clock = _Clock(timings)
    n, n_joints = known_weights.shape
    unknown_idx = np.flatnonzero(unknown)
    Q_u = Q.rows(unknown_idx) if isinstance(Q, InpaintingOperator) else sp.csr_matrix(Q)[unknown_idx]
    known_only = sp.diags((~unknown).astype(np.float64)) @ known_weights
    regions = _region_positions(Q_u[:, unknown_idx]) if unknown_idx.size else []
    clock.lap("laplacian")
    rows, cols, vals = [], [], []
    for positions in regions:
        Q_r = Q_u[positions]
        rhs = -(Q_r @ known_only).tocsc()
        rhs.eliminate_zeros()
        active = np.flatnonzero(np.diff(rhs.indptr))  # joints non-zero on the boundary
        clock.lap("solve")
        if active.size:
            solve = factorize(Q_r[:, unknown_idx[positions]], solver)
            clock.lap("factorization")
            X = solve(rhs[:, active])
            r, c = np.nonzero(np.abs(X) > 0)
            rows.append(positions[r])
            cols.append(active[c])
            vals.append(X[r, c])
        clock.lap("solve")
    if not rows:
        return sp.csr_matrix((unknown_idx.size, n_joints))
    return sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(unknown_idx.size, n_joints),
    )


class _Clock:
    """Adds the time since the previous lap to ``timings[name]``."""

    def __init__(self, timings):
        self.timings, self.last = timings, time.perf_counter()

    def lap(self, name):
        now = time.perf_counter()
        self.timings[name] = self.timings.get(name, 0.0) + now - self.last
        self.last = now
