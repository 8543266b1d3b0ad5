"""The array front door: :func:`transfer_weights` and its :class:`TransferResult`.

Stages: clean-up (weld, orient) → closest-point match → inner layers → anchors for
unmatched pieces → inpainting → smoothing → influence limiting → back to the original points.
"""

import logging
import time

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from . import cleanup, contact, influences, inpainting, islands, layers, neighbourhood, smoothing, winding
from .native import jit
from ..errors import InputError, MeshError
from .matching import BodySurface, angle_ok, match
from .results import IslandReport, TransferResult
from ..settings import DEFAULT_SETTINGS, TOLERANCES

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


# Nearest weighted points looked at for a point in no face (ties are shared).
_TIED_NEIGHBOURS = 8


def _stage(name):
    """Announce a stage; front ends (the CLI's progress line) read the ``stage`` attribute."""
    log.info("%s", name, extra={"stage": name})


def _set_rows(W, rows, values):
    """Copy of csr ``W`` with ``rows`` ((r,) int) replaced by csr ``values`` ((r,J))."""
    keep = np.ones(W.shape[0])
    keep[rows] = 0.0
    scatter = sp.csr_matrix((np.ones(rows.size), (rows, np.arange(rows.size))), shape=(W.shape[0], rows.size))
    return (sp.diags(keep) @ W + scatter @ values).tocsr()


class _Solve:
    """State of one garment's solve on the welded mesh (internal)."""

    def __init__(self, body, V, F, settings, max_distance, mask):
        _stage("closest point")
        started = time.perf_counter()
        F, self.F_oriented, normals = winding.one_sided_faces(V, F)
        self.V, self.F, self.settings, self.D = V, F, settings, max_distance
        # Points this close lie on the body: pulled, left unsmoothed, may be inner layers.
        self.contact_distance = settings.contact_width * max_distance
        self.timings = {}
        self.labels, self.count = cleanup.vertex_components(F, len(V))
        self.m = match(body, V, normals, max_distance, settings.max_angle, settings.allow_flipped_normals)
        self.flipped_pieces, normals = self._orient_pieces(normals, body)
        self.timings["closest_point"] = time.perf_counter() - started
        started = time.perf_counter()
        self.inner_layer = self._inner_layers(body, normals, mask)
        self.wraps_another_part = self._wrapping(body, normals)
        self.timings["inner_layers"] = time.perf_counter() - started
        self.masked = mask & self.m["matched"]
        self.known = self.m["matched"] & ~mask
        self.mask = mask
        self.fallback = np.zeros(len(V), dtype=bool)
        self.inpainted = np.zeros(len(V), dtype=bool)
        self.W = sp.diags(self.known.astype(np.float64)) @ self.m["weights"]
        self.reports = {}
        self.pending = []
        # Large meshes find the smoothing region beside the factorisation.
        self.regions = neighbourhood.SmoothingRegions(V, F, max_distance, jit.worth_it(len(F)))

    def _orient_pieces(self, normals, body):
        flip = winding.inward_pieces(self.V, self.F_oriented, normals, self.labels, self.count, self.m, body, self.D)
        if flip.any():
            sign = np.where((self.labels >= 0) & flip[np.maximum(self.labels, 0)], -1.0, 1.0)
            self.m["cos"] = self.m["cos"] * sign
            normals = normals * sign[:, None]
            # The faces turn with their normals: the inner layers' rays meet faces by how they face.
            turned = flip[self.labels[self.F_oriented[:, 0]]]
            self.F_oriented = np.where(turned[:, None], self.F_oriented[:, ::-1], self.F_oriented)
            ok = angle_ok(self.m["cos"], normals, normals, self.settings.max_angle, self.settings.allow_flipped_normals)
            self.m["within_angle"] = ok
            self.m["matched"] = ok & self.m["within_distance"]
        return int(flip.sum()), normals

    def _inner_layers(self, body, normals, mask):
        # The inner layer of a garment with thickness faces the body: matched, not inpainted.
        inner = np.zeros(len(self.V), dtype=bool)
        if self.settings.inner_layers:
            inner[layers.inner_layer_points(self.V, self.F_oriented, normals, self.m, body, self.D,
                                            self.settings.max_angle, self.contact_distance)] = True
            inner &= ~mask  # the artist's inpaint mask wins
            self.m["within_angle"] = self.m["within_angle"] | inner
            self.m["matched"] = self.m["matched"] | inner
        return inner

    def _wrapping(self, body, normals):
        """(n,) bool: unmatched points within D facing away from the body, with another part behind them."""
        wrapping = np.zeros(len(self.V), dtype=bool)
        if self.settings.closest_prior > 0:  # only the pull asks
            m = self.m
            points = np.flatnonzero(~m["matched"] & m["within_distance"] & (m["cos"] < 0))
            wrapping[points] = layers.another_part_behind(self.V, normals, points, body, self.D)
        return wrapping

    def smoothing_strength(self):
        """(n,) blend factor of a sweep: none in contact, ramping in from ``contact_width`` × D to D."""
        ramp = contact.smoothing_ramp(self.m["sq_dist"], self.D, self.settings.contact_width)
        return self.settings.smooth_strength * ramp

    def _prior(self):
        """Pull toward the closest-point weights, (n,) strengths and (n,J) targets, or None."""
        mu = self.settings.closest_prior
        if mu <= 0:
            return None
        # m_i / D²: a pull per unit area, over the area D² the match reaches, on any mesh.
        # Points beyond the pull's reach bring no joints into the solve (each joint
        # costs a pass over the factor).
        share = contact.pull_weight(self.m["sq_dist"], self.m["within_angle"], self.D, self.settings.contact_width,
                                    self.settings.pull_reach)
        strength = mu * self.Q.mass / (self.D * self.D) * share
        strength[self.mask] = 0.0  # points the artist forced to be inpainted are never pulled to a copy
        # A sleeve's underside faces the torso with the arm behind it: pulled to the torso, it tears from the arm.
        strength[self.wraps_another_part] = 0.0
        return strength, self.m["weights"]

    def pieces(self):
        """Vertex ids of every piece, (count,) list of int arrays, grouped in one sort."""
        order = np.argsort(self.labels, kind="stable")
        order = order[self.labels[order] >= 0]
        return np.split(order, np.flatnonzero(np.diff(self.labels[order])) + 1) if order.size else []

    def anchor(self, anchors, weights, policy_name, piece_id, gap=0.0):
        """Fix ``anchors`` to ``weights`` ((a,J) csr); written in one go by :meth:`flush`."""
        self.known[anchors] = True
        self.fallback[anchors] = True
        self.pending.append((anchors, weights))
        self.reports[piece_id] = (policy_name, gap)

    def flush(self):
        # One row replacement for all anchors: per-piece replacement is O(n) each.
        if self.pending:
            rows = np.concatenate([a for a, _ in self.pending])
            self.W = _set_rows(self.W, rows, sp.vstack([w for _, w in self.pending]).tocsr())
            self.pending = []

    def solve(self, piece_ids):
        """Inpaint the unknown vertices of the given pieces."""
        self.flush()
        in_pieces = np.isin(self.labels, list(piece_ids)) if piece_ids else np.zeros(len(self.V), bool)
        unknown = in_pieces & ~self.known
        if not unknown.any():
            return
        if not hasattr(self, "Q"):  # built once, only for garments with something to inpaint
            _stage("inpainting")
            started = time.perf_counter()
            self.Q = inpainting.InpaintingOperator(self.V, self.F, self.settings.dirichlet_weight)
            self.timings["laplacian"] = time.perf_counter() - started
        self.regions.add(unknown)
        try:
            X = inpainting.inpaint(self.Q, self.W, unknown, self.settings.solver, self.timings, self._prior())
        except ArithmeticError as exc:  # a region's system is singular: only broken geometry does that
            raise MeshError(f"the inpainting system of {int(unknown.sum())} points cannot be solved ({exc}); "
                            "look for collapsed or overlapping faces") from exc
        rows = np.flatnonzero(unknown)
        self.W = _set_rows(self.W, rows, X)
        self.known[rows] = True
        self.inpainted[rows] = True


def _unreferenced_weights(state):
    """Points in no face copy the nearest weighted garment point (or the body).

    Equidistant nearest points (a regular grid) share the copy equally, so
    rounding under a rigid motion cannot pick a different one.
    """
    loose = np.flatnonzero(state.labels < 0)
    if loose.size == 0:
        return
    weighted = np.flatnonzero(state.labels >= 0)
    if weighted.size:
        k = min(_TIED_NEIGHBOURS, weighted.size)
        dist, nearest = cKDTree(state.V[weighted]).query(state.V[loose], k=k)
        dist, nearest = dist.reshape(loose.size, k), nearest.reshape(loose.size, k)
        tied = dist <= dist[:, :1] * (1.0 + TOLERANCES.tie) + np.finfo(float).tiny
        share = tied / tied.sum(axis=1, keepdims=True)
        rows = np.repeat(np.arange(loose.size), k)
        blend = sp.csr_matrix((share.ravel(), (rows, weighted[nearest].ravel())), shape=(loose.size, len(state.V)))
        state.W = _set_rows(state.W, loose, (blend @ state.W).tocsr())
    else:
        state.W = _set_rows(state.W, loose, state.m["weights"][loose])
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
    rep, welded = cleanup.weld_map(V, TOLERANCES.merge * scale)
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
    state = _Solve(body, V[welded], cleanup.solve_faces(F, rep), settings, D, mask)
    if own_body:  # nothing reads it after the match; its search tree would sit under the smoothing's peak
        body = None
    islands.anchor_unmatched_pieces(state)
    _unreferenced_weights(state)
    _stage("smoothing")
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
    _stage("influences")
    t0 = time.perf_counter()
    W = influences.limit_influences(W, K, settings.prune)
    W = _repair_empty_rows(W, state.m["weights"], K)
    state.timings["influences"] = time.perf_counter() - t0
    state.timings["total"] = time.perf_counter() - started
    return _result(state, W[rep], rep, region, K, D)


def _repair_empty_rows(W, closest, K):
    empty = np.flatnonzero(np.diff(W.indptr) == 0)
    if empty.size:
        log.warning("%d points lost every weight in the solve; they copy the closest body point", empty.size)
        W = _set_rows(W, empty, influences.limit_influences(closest[empty], K, "hard"))
    return W


def _result(state, W, rep, region, K, D):
    m = state.m
    n_matched = np.bincount(np.maximum(state.labels, 0), weights=(m["matched"] & (state.labels >= 0)), minlength=state.count)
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
        rejected_distance=(~m["within_distance"])[rep],
        rejected_angle=(m["within_distance"] & ~m["within_angle"])[rep],
        inner_layer=state.inner_layer[rep],
        masked=state.masked[rep],
        unreferenced=(state.labels < 0)[rep],
        islands=reports,
        flipped_pieces=state.flipped_pieces,
        max_influences=int(K),
        max_distance=float(D),
        timings=dict(state.timings),
    )
