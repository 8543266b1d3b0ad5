"""Discrete operators of a triangle mesh: cotangent Laplacian and lumped Voronoi mass.

Both are built from the same per-corner cotangents, clamped so zero-area and sliver
triangles stay finite (the paper's code gets inf/NaN there), and the mass is floored
so M⁻¹ exists at vertices in no proper triangle.
"""

import numpy as np
import scipy.sparse as sp

from .native import geometry_loops, jit
from ..settings import TOLERANCES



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
    if jit.worth_it(len(F)):
        terms = jit.compiled(geometry_loops.triangle_terms)
        return terms(np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64),
                     float(TOLERANCES.max_cotangent))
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
    if jit.worth_it(len(F)):
        arrays = jit.compiled(geometry_loops.cotangent_laplacian)(np.ascontiguousarray(F, dtype=np.int64), cot, n)
        return sp.csr_matrix(arrays[::-1], shape=(n, n))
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
    if jit.worth_it(len(F)):
        mass = jit.compiled(geometry_loops.corner_mass_sums)(np.ascontiguousarray(F, dtype=np.int64), cot,
                                                          double_area, sq, n)
        return _floored(mass)
    area = 0.5 * double_area
    # Voronoi area of corner i: edges ij and ik weighted by the opposite cotangents.
    voronoi = np.stack([(sq[(i + 2) % 3] * cot[(i + 2) % 3] + sq[(i + 1) % 3] * cot[(i + 1) % 3]) / 8.0
                        for i in range(3)], axis=1)
    obtuse = (cot < 0).T
    per_corner = np.where(obtuse.any(axis=1)[:, None], np.where(obtuse, area[:, None] / 2.0, area[:, None] / 4.0),
                          voronoi)
    return _floored(np.bincount(F.ravel(), weights=per_corner.ravel(), minlength=n))


def _floored(mass):
    positive = mass[mass > 0]
    floor = TOLERANCES.mass_floor * (positive.mean() if positive.size else 1.0)
    return np.maximum(mass, floor)


def laplacian_and_mass(V, F):
    """Cotangent Laplacian and Voronoi mass sharing one pass over the triangles.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int array

    Returns
    -------
    L : (n,n) scipy.sparse.csr_matrix
        As :func:`cotangent_laplacian`.
    mass : (n,) float64 array
        As :func:`voronoi_mass`.
    """
    terms = _triangle_terms(V, F)
    return _laplacian(F, terms[0], V.shape[0]), _voronoi(F, *terms, V.shape[0])

