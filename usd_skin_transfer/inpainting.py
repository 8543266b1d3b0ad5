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
    P = V[F]
    cot = np.empty(F.shape, dtype=np.float64)
    cross = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    double_area = np.linalg.norm(cross, axis=1)
    # Floor the area by the edge lengths so a zero-area triangle gives a large
    # but finite cotangent instead of inf/NaN (the paper's code breaks there).
    sq_edges = np.stack([np.sum((P[:, (i + 2) % 3] - P[:, (i + 1) % 3]) ** 2, axis=1) for i in range(3)], axis=1)
    floor = sq_edges.max(axis=1) / TOLERANCES.max_cotangent
    safe_area = np.maximum(double_area, np.maximum(floor, np.finfo(float).tiny))
    for i in range(3):
        a = P[:, (i + 1) % 3] - P[:, i]
        b = P[:, (i + 2) % 3] - P[:, i]
        cot[:, i] = np.einsum("ij,ij->i", a, b) / safe_area
    np.clip(cot, -TOLERANCES.max_cotangent, TOLERANCES.max_cotangent, out=cot)
    return cot, double_area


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
    n = V.shape[0]
    cot, _ = _corner_cotangents(V, F)
    # Corner i is opposite the edge (i+1, i+2).
    rows = np.concatenate([F[:, (i + 1) % 3] for i in range(3)])
    cols = np.concatenate([F[:, (i + 2) % 3] for i in range(3)])
    vals = 0.5 * np.concatenate([cot[:, i] for i in range(3)])
    off = sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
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
    cot, double_area = _corner_cotangents(V, F)
    P = V[F]
    area = 0.5 * double_area
    sq = np.stack([np.sum((P[:, (i + 2) % 3] - P[:, (i + 1) % 3]) ** 2, axis=1) for i in range(3)], axis=1)
    per_corner = np.empty_like(cot)
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        # Voronoi area of corner i: edges ij and ik weighted by the opposite cotangents.
        per_corner[:, i] = (sq[:, k] * cot[:, k] + sq[:, j] * cot[:, j]) / 8.0
    obtuse = cot < 0
    any_obtuse = obtuse.any(axis=1)
    per_corner[any_obtuse] = (area[any_obtuse, None] / 4.0) * np.ones(3)
    per_corner[obtuse] = np.repeat(area[:, None], 3, axis=1)[obtuse] / 2.0
    mass = np.bincount(F.ravel(), weights=per_corner.ravel(), minlength=V.shape[0])
    positive = mass[mass > 0]
    floor = TOLERANCES.mass_floor * (positive.mean() if positive.size else 1.0)
    return np.maximum(mass, floor)


def inpainting_operator(V, F, dirichlet_weight):
    """Assemble the unit-free quadratic form Q = −λL + L M̃⁻¹ L.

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
    """
    L = cotangent_laplacian(V, F)
    mass = voronoi_mass(V, F)
    normalised_inverse = sp.diags(mass.sum() / mass)
    Q = L @ normalised_inverse @ L
    if dirichlet_weight:
        Q = Q - dirichlet_weight * L
    return Q.tocsr()


def unknown_regions(Q, unknown):
    """Connected components of the unknown rows in the graph of Q.

    Parameters
    ----------
    Q : (n,n) scipy.sparse.csr_matrix
    unknown : (n,) bool array

    Returns
    -------
    regions : list of (r,) int64 arrays
        Vertex indices of each region, small regions batched together.
    """
    idx = np.flatnonzero(unknown)
    if idx.size == 0:
        return []
    count, labels = csgraph.connected_components(Q[idx][:, idx], directed=False)
    order = np.argsort(labels, kind="stable")
    splits = np.flatnonzero(np.diff(labels[order])) + 1
    groups = np.split(idx[order], splits)
    big = [g for g in groups if g.size >= _BATCH_REGION_SIZE]
    small = [g for g in groups if g.size < _BATCH_REGION_SIZE]
    if small:
        big.append(np.sort(np.concatenate(small)))
    return big


def cholmod_available():
    """True when the CHOLMOD backend (kvxopt) can be used."""
    return _cholmod is not None


def solve_spd(A, B, solver="auto"):
    """Solve A X = B for symmetric positive definite sparse A.

    Parameters
    ----------
    A : (r,r) scipy.sparse matrix
    B : (r,k) float64 array
    solver : str
        ``"cholmod"``, ``"scipy"`` or ``"auto"`` (CHOLMOD when installed).

    Returns
    -------
    X : (r,k) float64 array
    """
    if solver == "auto":
        solver = "cholmod" if _cholmod is not None else "scipy"
    if solver == "cholmod":
        if _cholmod is None:
            raise RuntimeError("solver 'cholmod' needs kvxopt (pip install kvxopt)")
        return _solve_cholmod(A, B)
    return _solve_scipy(A, B)


def _solve_cholmod(A, B):
    lower = sp.tril(A).tocoo()
    S = _kv_spmatrix(lower.data, lower.row.astype(np.int64), lower.col.astype(np.int64), A.shape)
    _cholmod.options["supernodal"] = 2
    factor = _cholmod.symbolic(S)
    _cholmod.numeric(S, factor)
    rhs = _kv_matrix(np.asfortranarray(B, dtype=np.float64))
    _cholmod.solve(factor, rhs)
    return np.array(rhs)


def _solve_scipy(A, B):
    lu = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", options={"SymmetricMode": True})
    return lu.solve(np.asarray(B, dtype=np.float64))


def inpaint(Q, known_weights, unknown, solver="auto", timings=None):
    """Inpaint the unknown rows: Q_uu X = −Q_uk W_k, per region, active joints only.

    Parameters
    ----------
    Q : (n,n) scipy.sparse.csr_matrix
        The inpainting operator.
    known_weights : (n,J) scipy.sparse.csr_matrix
        Weights of the known rows; unknown rows are ignored.
    unknown : (n,) bool array
        Rows to solve for. Every region must touch a known row.
    solver : str
    timings : dict, optional
        Accumulates ``"factorization"`` (factor + solve) seconds.

    Returns
    -------
    X : (u,J) scipy.sparse.csr_matrix
        Solved weights of the unknown rows, in ``np.flatnonzero(unknown)`` order.
    """
    import time

    n, n_joints = known_weights.shape
    unknown_idx = np.flatnonzero(unknown)
    position = np.full(n, -1, dtype=np.int64)
    position[unknown_idx] = np.arange(unknown_idx.size)
    known_only = sp.diags((~unknown).astype(np.float64)) @ known_weights
    rows, cols, vals = [], [], []
    for region in unknown_regions(Q, unknown):
        started = time.perf_counter()
        Q_r = Q[region]
        rhs = -(Q_r @ known_only)
        active = np.unique(rhs.nonzero()[1])
        if active.size:
            X = solve_spd(Q_r[:, region], rhs[:, active].toarray(), solver)
            r, c = np.nonzero(np.abs(X) > 0)
            rows.append(position[region][r])
            cols.append(active[c])
            vals.append(X[r, c])
        if timings is not None:
            timings["solve"] = timings.get("solve", 0.0) + time.perf_counter() - started
    if not rows:
        return sp.csr_matrix((unknown_idx.size, n_joints))
    return sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(unknown_idx.size, n_joints),
    )
