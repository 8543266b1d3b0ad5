"""The array front door: :func:`transfer_weights` and its :class:`TransferResult`.

Stages: clean-up (weld, orient, one side of double-sided shells) → closest-point match →
inner layers → anchors for unmatched pieces → inpainting → smoothing → relaxation → influence limiting →
back shells take their fronts' weights → back to the original points. The state of one
garment's solve is :class:`.solve.Solve`.
"""

import logging
import time

import numpy as np

from ..errors import InputError
from ..settings import DEFAULT_SETTINGS
from . import cleanup, influences, islands, neighbourhood, relaxation, shells, smoothing
from .matching import BodySurface
from .nearest import nearest_shares
from .results import IslandReport, TransferResult
from .rows import set_rows
from .solve import Solve, announce_stage

log = logging.getLogger(__name__)


def _validate_garment(V, F):
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64).reshape(-1, 3) if np.size(F) else np.zeros((0, 3), np.int64)
    if V.ndim != 2 or V.shape[1] != 3:
        raise InputError(f"garment points must be (n,3), got {V.shape}")
    if not np.all(np.isfinite(V)):
        raise InputError(f"garment has {int((~np.isfinite(V)).any(axis=1).sum())} NaN or infinite points")
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise InputError("garment triangle indices out of range")
    return V, F


def _unreferenced_weights(state):
    """Points in no face copy the nearest weighted garment point (or the body), ties shared."""
    loose = np.flatnonzero((state.labels < 0) & (state.front_of < 0))
    if loose.size == 0:
        return
    weighted = np.flatnonzero(state.labels >= 0)
    if weighted.size:
        _, shares = nearest_shares(state.V[weighted], state.V[loose])
        state.W = set_rows(state.W, loose, (shares @ state.W[weighted]).tocsr())
    else:
        state.W = set_rows(state.W, loose, state.m["weights"][loose])
    state.fallback[loose] = True


def transfer_weights(V_body, F_body, W_body, V_garment, F_garment, settings=None, *, body=None, inpaint_mask=None):
    """Transfer skin weights from a body surface to a garment.

    Parameters
    ----------
    V_body : (nb,3) float array or None
        Body points (ignored when ``body`` is given).
    F_body : (mb,3) int array or None
    W_body : (nb,J) dense array or scipy.sparse matrix, or None
    V_garment : (n,3) float array
        Garment points, in the body's space.
    F_garment : (m,3) int array
        Garment triangles.
    settings : TransferSettings, optional
    body : BodySurface, optional
        A prepared body, reused across garments.
    inpaint_mask : (n,) bool array, optional
        Points that must be inpainted, never copied.

    Returns
    -------
    result : TransferResult
    """
    settings = settings or DEFAULT_SETTINGS
    own_body = body is None
    body = body if body is not None else BodySurface(V_body, F_body, W_body)
    V, F = _validate_garment(V_garment, F_garment)
    started = time.perf_counter()
    diag = cleanup.bounding_diagonal(V)
    scale = diag if diag > 0 else cleanup.bounding_diagonal(body.V)
    rep, welded = cleanup.weld(V, F, scale)
    # D from the welded points: duplicated points would tilt the principal axes.
    welded_diag = cleanup.bounding_diagonal(V[welded]) if welded.size < len(V) else diag
    D = settings.max_distance_ratio * (welded_diag if welded_diag > 0 else scale)
    mask = np.zeros(len(welded), dtype=bool)
    if inpaint_mask is not None:
        inpaint_mask = np.asarray(inpaint_mask, dtype=bool)
        if inpaint_mask.shape != (len(V),):
            raise InputError(f"inpaint mask has shape {inpaint_mask.shape} for {len(V)} points")
        np.logical_or.at(mask, rep, inpaint_mask)
    K = settings.max_influences or body.max_influences
    state = Solve(body, V[welded], cleanup.solve_faces(F, rep), settings, D, mask)
    if own_body:  # nothing reads it after the match; its search tree would sit under the smoothing's peak
        body = None
    relaxing = _relaxation(state)
    islands.anchor_unmatched_pieces(state)
    _unreferenced_weights(state)
    announce_stage("smoothing")
    t0 = time.perf_counter()
    A, region = state.regions.result()
    # The seam between copied and inpainted weights is smoothed, within D of it on both
    # sides; deeper in a large inpainted region the solve is already as smooth as it
    # gets, and sweeps would pull it toward a harmonic field (kinks at its anchors).
    seam_side = ~state.inpainted | neighbourhood.near_fixed(state.V, A, state.inpainted, D)
    region &= (state.labels >= 0) & seam_side
    W = smoothing.smooth(state.W, state.F, region, settings.smooth_steps, state.smoothing_strength(),
                         adjacency_matrix=A)
    state.timings["smoothing"] = time.perf_counter() - t0
    W = _relaxed(state, W, relaxing)
    announce_stage("influences")
    t0 = time.perf_counter()
    W = _limited_with_backs(state, W, K, settings.prune)
    W = _repair_empty_rows(W, state.m["weights"], K)
    state.timings["influences"] = time.perf_counter() - t0
    state.timings["total"] = time.perf_counter() - started
    return _result(state, W[rep], rep, region, K, D)


def _relaxation(state):
    """Every weighted point's relaxation (:mod:`.relaxation`), its factorisation started; None when off."""
    settings = state.settings
    weighted = state.labels >= 0
    if settings.relax_reach <= 0 or not weighted.any():
        return None
    Q = state.inpainting_operator()
    springs = relaxation.spring_stiffness(Q.mass, state.m["sq_dist"], state.D, settings.relax_reach,
                                          settings.relax_contact_reach, settings.contact_width)
    return relaxation.Relaxation(Q.L, weighted, springs, settings.solver)


def _relaxed(state, W, relaxing):
    """The swept weights relaxed under the Dirichlet energy, or as they are when off."""
    if relaxing is None:
        return W
    announce_stage("relaxation")
    t0 = time.perf_counter()
    W = relaxing.apply(W)
    state.timings["relaxation"] = time.perf_counter() - t0
    return W


def _limited_with_backs(state, W, K, prune):
    """``W`` cut to K influences, and every back shell's rows from its front's (:mod:`.shells`).

    A back that copies its front takes its twins' limited rows; one meshed on its own, the
    front's weights where it lies on it, limited in turn.
    """
    own, own_weights = shells.interpolated_backs(state.V, state.F, state.labels, state.front_of, state.copied_back, W)
    W = influences.limit_influences(W, K, prune)
    back = np.flatnonzero(state.front_of >= 0)
    if back.size:
        W = set_rows(W, back, W[state.front_of[back]])
    if own.size:
        W = set_rows(W, own, influences.limit_influences(own_weights, K, prune))
    return W


def _repair_empty_rows(W, closest, K):
    empty = np.flatnonzero(np.diff(W.indptr) == 0)
    if empty.size:
        log.warning("%d points lost every weight in the solve; they copy the closest body point", empty.size)
        W = set_rows(W, empty, influences.limit_influences(closest[empty], K, "hard"))
    return W


def _result(state, W, rep, region, K, D):
    m, back = state.m, state.front_of >= 0
    n_matched = np.bincount(np.maximum(state.labels, 0), weights=(m["matched"] & (state.labels >= 0)),
                            minlength=state.count)
    sizes = np.bincount(state.labels[state.labels >= 0], minlength=state.count)
    reports = tuple(
        IslandReport(c, int(sizes[c]), int(n_matched[c]), *state.reports.get(c, (islands.POLICY_MATCHED, 0.0)))
        for c in range(state.count)
    )
    return TransferResult(
        weights_csr=W.tocsr(),
        matched=(state.known & ~state.inpainted & ~state.fallback)[rep],
        inpainted=(state.inpainted & ~state.fallback)[rep],
        fallback=state.fallback[rep],
        smoothed=region[rep],
        rejected_distance=(~m["within_distance"] & ~back)[rep],
        rejected_angle=(m["within_distance"] & ~m["within_angle"] & ~back)[rep],
        inner_layer=state.inner_layer[rep],
        masked=state.masked[rep],
        unreferenced=((state.labels < 0) & ~back)[rep],
        back_shell=back[rep],
        islands=reports,
        flipped_pieces=state.flipped_pieces,
        max_influences=int(K),
        max_distance=float(D),
        timings=dict(state.timings),
    )
