"""The plain method of Abdrashitov et al. 2023, as the authors' Python sample does it.

"Robust Skin Weights Transfer via Weight Inpainting" (SIGGRAPH Asia 2023 TC).
This module is the *baseline*: it reproduces the behaviour of the authors'
Python sample (adapted to libigl 2.6) stage by stage, including the details
that change the output:

* matching: closest point on the body (``igl.point_mesh_squared_distance``),
  barycentric interpolation of weights and vertex normals, accepted when
  ``sqrD <= D**2`` and ``degrees(arccos(dot(n1, n2))) <= max_angle`` with *no*
  clipping of the dot product, so a NaN angle (zero normal, dot > 1 by
  rounding) means "unmatched"; ``D = 0.05 * bbox diagonal`` of the garment;
* inpainting: ``L = 2 * cotmatrix``, Voronoi mass, ``Q = -L + L M^-1 L``,
  ``igl.min_quad_with_fixed(Q, 0, known, W_known, -, -, pd=True)`` on every
  joint column;
* smoothing region: the unmatched vertices plus, for each unmatched seed in
  index order, the not-yet-marked vertices reachable from it through
  not-yet-marked vertices closer than D (strictly) to the *seed* (order
  dependent);
* smoothing: ``steps`` in-place Gauss-Seidel sweeps in vertex-index order,
  ``w_i <- (1 - alpha) w_i + alpha * mean(w_j, j in 1-ring)``.

It is written to be obviously correct, not fast (per-vertex Python loops; the quality
baselines run the smoothing's loop compiled, :mod:`.reference_loops`, while
``benchmarks/speed.py`` times the sample's Python); the production path lives in
:mod:`usd_skin_transfer.core.transfer` and is checked against these functions stage by
stage.  No influence limiting and no renormalisation happen here.  The matching stage
lives in :mod:`.reference_matching`.
"""

import igl
import numpy as np
import scipy.sparse as sp

from ..core.native import jit
from . import reference_loops
from .reference_matching import (
    ANGLE_DEGREES,
    DISTANCE_RATIO,
    as_dense,
    as_mesh,
    reference_distance,
    reference_match,
)

#: The sample's number of smoothing sweeps and blend factor.
SMOOTH_STEPS = 10
SMOOTH_ALPHA = 0.2


def reference_quadratic(V_garment, F_garment):
    """The sample's inpainting energy matrix.

    Parameters
    ----------
    V_garment : (n, 3) float array
    F_garment : (m, 3) int array

    Returns
    -------
    (n, n) scipy.sparse.csc_matrix
        ``Q = -L + L M^-1 L`` with ``L = 2 * igl.cotmatrix`` and ``M`` the
        Voronoi mass matrix.
    """
    V_garment, F_garment = as_mesh(V_garment, F_garment)
    L = 2 * igl.cotmatrix(V_garment, F_garment)
    M = igl.massmatrix(V_garment, F_garment, igl.MASSMATRIX_TYPE_VORONOI)
    Minv = sp.diags(1.0 / M.diagonal())
    return sp.csc_matrix(-L + L @ Minv @ L)


def reference_inpaint(V_garment, F_garment, W_closest, matched):
    """Inpaint the unmatched rows by minimising trace(W^T Q W) with matched rows fixed.

    Parameters
    ----------
    V_garment : (n, 3) float array
    F_garment : (m, 3) int array
    W_closest : (n, J) float array
        Weights; the rows where ``matched`` is True are kept fixed.
    matched : (n,) bool array

    Returns
    -------
    (n, J) float array
        Matched rows equal to ``W_closest``; the others solved by
        ``igl.min_quad_with_fixed`` (Eigen SimplicialLLT on Q_uu), all columns.

    Raises
    ------
    ValueError
        If no vertex is matched (the problem has no anchor).
    """
    W_closest = as_dense(W_closest)
    matched = np.asarray(matched, dtype=bool)
    if matched.all():
        return W_closest.copy()
    if not matched.any():
        raise ValueError("reference_inpaint: no matched vertex, nothing to anchor the inpainting")
    n, J = W_closest.shape
    Q = reference_quadratic(V_garment, F_garment)
    known = np.flatnonzero(matched).astype(np.int64)
    return igl.min_quad_with_fixed(
        Q, np.zeros((n, J)), known, np.ascontiguousarray(W_closest[matched]),
        sp.csc_matrix((0, n)), np.zeros((0, J)), True)


def reference_smoothing_region(V_garment, F_garment, matched, distance=None, adjacency=None):
    """The sample's smoothing region (order-dependent DFS from each unmatched seed).

    Parameters
    ----------
    V_garment : (n, 3) float array
    F_garment : (m, 3) int array
    matched : (n,) bool array
    distance : float, optional
        D; default :func:`reference_distance` of the garment.
    adjacency : list of lists, optional
        ``igl.adjacency_list(F_garment)``, if already computed.

    Returns
    -------
    (n,) bool array
        Unmatched vertices, plus, for each unmatched seed in index order, the
        vertices not marked yet that are reachable from it through vertices
        not marked yet and strictly closer than D to the seed.
    """
    V = np.ascontiguousarray(V_garment, dtype=np.float64)
    if distance is None:
        distance = reference_distance(V)
    if adjacency is None:
        adjacency = igl.adjacency_list(np.ascontiguousarray(F_garment, dtype=np.int64))
    region = ~np.asarray(matched, dtype=bool)
    for seed in np.flatnonzero(region):
        p = V[seed]
        stack = [seed]
        while stack:
            v = stack.pop()
            for nn in adjacency[v]:
                if not region[nn] and np.linalg.norm(p - V[nn]) < distance:
                    region[nn] = True
                    stack.append(nn)
    return region


def reference_smooth(F_garment, W, region, steps=SMOOTH_STEPS, alpha=SMOOTH_ALPHA, adjacency=None, *,
                     compiled=False):
    """The sample's smoothing: in-place Gauss-Seidel sweeps in vertex-index order.

    Parameters
    ----------
    F_garment : (m, 3) int array
        Garment triangles (defines the 1-rings).
    W : (n, J) float array
        Weights to smooth (not modified).
    region : (n,) bool array
        Vertices that are updated; the others only feed their neighbours.
    steps : int
        Number of sweeps.
    alpha : float
        Blend factor.
    adjacency : list of lists, optional
        ``igl.adjacency_list(F_garment)``, if already computed.
    compiled : bool
        Run the same loop compiled (:mod:`.reference_loops`, equal to the last bit)
        on regions large enough to pay numba's load. Off, the sweeps run in Python
        as in the authors' sample, which ``benchmarks/speed.py`` times.

    Returns
    -------
    (n, J) float array
        Each sweep sets, for i in region in increasing order,
        ``w_i <- (1 - alpha) w_i + alpha * mean(w_j, j in 1-ring(i))`` using the
        values already updated in this sweep.  A vertex without neighbours is
        scaled by ``1 - alpha`` (what the sample's loop does).
    """
    if adjacency is None:
        adjacency = igl.adjacency_list(np.ascontiguousarray(F_garment, dtype=np.int64))
    Ws = as_dense(W).copy()
    order = np.flatnonzero(np.asarray(region, dtype=bool))
    if compiled and (jit.numba_loaded() or order.size * steps >= jit.THRESHOLDS.reference_sweep_rows):
        indptr = np.concatenate([[0], np.cumsum([len(ring) for ring in adjacency])]).astype(np.int64)
        indices = np.fromiter((j for ring in adjacency for j in ring), dtype=np.int64, count=indptr[-1])
        jit.compiled(reference_loops.gauss_seidel_sweeps)(Ws, order, indptr, indices, steps, float(alpha))
        return Ws
    rings = [np.asarray(adjacency[i], dtype=np.int64) for i in order]
    for _ in range(steps):
        for i, ring in zip(order, rings):
            new = (1.0 - alpha) * Ws[i]
            if len(ring):
                new += alpha * (Ws[ring].sum(axis=0) / len(ring))
            Ws[i] = new
    return Ws


def reference_transfer(V_body, F_body, W_body, V_garment, F_garment, *,
                       distance_ratio=DISTANCE_RATIO, max_angle=ANGLE_DEGREES,
                       smooth_steps=SMOOTH_STEPS, smooth_alpha=SMOOTH_ALPHA, compiled=False):
    """The whole plain method: match, inpaint, smooth.

    Parameters
    ----------
    V_body : (nb, 3) float array
    F_body : (mb, 3) int array
    W_body : (nb, J) float array or scipy sparse
    V_garment : (n, 3) float array
    F_garment : (m, 3) int array
    distance_ratio, max_angle, smooth_steps, smooth_alpha
        The sample's parameters (defaults: 0.05, 30, 10, 0.2).
    compiled : bool
        As for :func:`reference_smooth`.

    Returns
    -------
    W : (n, J) float array
        Final weights (no influence limiting, no renormalisation).
    matched : (n,) bool array
        Rows copied from the body.
    """
    D = reference_distance(V_garment, distance_ratio)
    matched, W_closest = reference_match(V_body, F_body, W_body, V_garment, F_garment, D, max_angle)
    W = reference_inpaint(V_garment, F_garment, W_closest, matched)
    if smooth_steps > 0:
        adjacency = igl.adjacency_list(np.ascontiguousarray(F_garment, dtype=np.int64))
        region = reference_smoothing_region(V_garment, F_garment, matched, D, adjacency)
        W = reference_smooth(F_garment, W, region, smooth_steps, smooth_alpha, adjacency, compiled=compiled)
    return W, matched


__all__ = [
    "reference_inpaint", "reference_quadratic", "reference_smooth", "reference_smoothing_region",
    "reference_transfer",
]
