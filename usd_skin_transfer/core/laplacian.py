"""Discrete operators of a triangle mesh: cotangent Laplacian and lumped Voronoi mass.

Both come from the same per-corner cotangents, computed intrinsically from edge
lengths after Sharp & Crane's mollification (*A Laplacian for Nonmanifold
Triangle Meshes*, SGP 2020, §4.5): every edge grows by one ε ≥ 0, the least that
gives each triangle's inequality a slack of δ = ``TOLERANCES.mollify`` × the mean
edge length. Every face is then a true triangle, so its stiffness matrix is
positive semi-definite and so is −L, on any mesh: slivers, needles, zero-area and
collinear faces, non-manifold edges and duplicated faces included; and every
point in a face has a positive area. With λ ≥ 0 and that mass, Q = −λL + L M̃⁻¹ L
is positive definite on every region that touches a fixed row. A mesh whose
triangles all have that slack keeps its lengths (ε = 0).
"""

import numpy as np
import scipy.sparse as sp

from ..settings import TOLERANCES
from .native import geometry_loops, jit


def _corner_cotangents(V, F):
    """Cotangent of each triangle corner, of the mollified triangles.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int array

    Returns
    -------
    cot : (m,3) float64 array
        ``cot[f, i]`` is the cotangent of the angle at corner ``i`` of face ``f``.
    double_area : (m,) float64 array
        Twice the (mollified) triangle areas.
    """
    cot, double_area, _ = _triangle_terms(V, F)
    return cot.T, double_area


def _triangle_terms(V, F):
    """Corner cotangents (3,m), twice the areas (m,) and squared edges (3,m), mollified.

    ``sq[i]`` is the edge opposite corner ``i``.
    """
    sq = edge_squares(V, F)
    epsilon = mollification(sq)
    if jit.worth_it(len(F)):
        return jit.compiled(geometry_loops.intrinsic_terms)(sq, epsilon)
    return _intrinsic_terms(sq, epsilon)


def edge_squares(V, F):
    """Squared length of the edge opposite each corner.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array

    Returns
    -------
    (3,m) float64 array
        ``sq[i]`` is the edge opposite corner ``i``.
    """
    F = np.ascontiguousarray(F, dtype=np.int64)
    if jit.worth_it(len(F)):
        return jit.compiled(geometry_loops.edge_squares)(np.ascontiguousarray(V, dtype=np.float64), F)
    return _edge_squares(V, F)


def _edge_squares(V, F):
    """(3,m) squared length of the edge opposite each corner, from contiguous coordinate rows."""
    corner = [[np.ascontiguousarray(V[:, d])[F[:, i]] for d in range(3)] for i in range(3)]
    sq = np.empty((3, len(F)))
    for i in range(3):
        p, q = corner[(i + 2) % 3], corner[(i + 1) % 3]
        sq[i] = (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2
    return sq


def mollification(sq):
    """ε added to every edge length so each triangle's inequality holds with slack δ.

    Parameters
    ----------
    sq : (3,m) float64 array
        Squared edge lengths, one column per triangle.

    Returns
    -------
    float
        ``max(0, δ − min slack)``, δ = ``TOLERANCES.mollify`` × the mean edge
        length (1 when every edge has length zero), the slack of edge i being
        l_j + l_k − l_i.
    """
    if sq.shape[1] == 0:
        return 0.0
    length = np.sqrt(sq)
    mean = float(length.mean())
    delta = TOLERANCES.mollify * (mean if mean > 0 else 1.0)
    slack = float((length.sum(axis=0) - 2.0 * length.max(axis=0)).min())
    return max(0.0, delta - slack)


def _intrinsic_terms(sq, epsilon):
    """Cotangents (law of cosines) and twice the areas (Heron) of the lengthened triangles."""
    if epsilon > 0:
        sq = (np.sqrt(sq) + epsilon) ** 2
    c, b, a = np.sort(np.sqrt(sq), axis=0)
    # Heron in the order that stays accurate for needles (Kahan): a >= b >= c.
    heron = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c))
    double_area = 0.5 * np.sqrt(np.maximum(heron, 0.0))
    cot = np.empty_like(sq)
    for i in range(3):
        cot[i] = (sq[(i + 1) % 3] + sq[(i + 2) % 3] - sq[i]) / (2.0 * double_area)
    return cot, double_area, sq


def cotangent_laplacian(V, F):
    """Cotangent Laplacian of the mollified triangles, negative semi-definite on any mesh.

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

