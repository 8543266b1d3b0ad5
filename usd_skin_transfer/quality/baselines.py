"""The three baselines our weights are compared with.

* :func:`closest_point_weights` copies the body's weights at the closest body
  surface point (what a naive transfer, Maya's Copy Skin Weights, does);
* :func:`plain_method_weights` runs the paper's plain method with its sample's
  defaults and no fallbacks, via :mod:`usd_skin_transfer.quality.reference`;
* :func:`anchored_plain_weights` is the simplest fix an engineer would try
  first: the plain method with every piece that has no match anchored by its
  points nearest the body.

:func:`top_influences` cuts any of them to K influences per point, as a DCC's
influence limit does before shipping, so they are compared with ours at the
same K.
"""

import logging

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from . import reference, reference_matching

#: Share of a piece's points, nearest the body first, that anchor a piece with no match.
ANCHOR_FRACTION = 0.2

log = logging.getLogger(__name__)


def closest_point_weights(garment_points, body_points, body_faces, body_weights, closest=None):
    """Baseline: copy the body's weights at the closest body surface point.

    Parameters
    ----------
    garment_points : (n, 3) float array
    body_points : (nb, 3) float array
    body_faces : (mb, 3) int array
    body_weights : (nb, J) float array or scipy sparse
    closest : tuple, optional
        The closest body points, as :func:`.reference_matching.reference_closest_point`
        gives them (found here when not given).

    Returns
    -------
    (n, J) float64 array
        Barycentric blend of the closest triangle's vertex weights.
    """
    F = np.asarray(body_faces, dtype=np.int64)
    _, tri, bary = (reference_matching.reference_closest_point(body_points, F, garment_points)
                    if closest is None else closest)
    return reference_matching.interpolate_barycentric(body_weights, bary, tri, F)


def plain_method_weights(garment_points, garment_faces, body_points, body_faces, body_weights):
    """Baseline: the paper's plain method with its sample's defaults, no fallbacks.

    Closest point matched within 0.05 × bbox diagonal and 30°, inpainting with
    ``Q = −L + L M⁻¹ L`` (``L = 2 cotmatrix``, Voronoi mass), 10 smoothing
    sweeps (α 0.2); see :mod:`usd_skin_transfer.quality.reference`.

    Parameters
    ----------
    garment_points : (n, 3) float array
    garment_faces : (m, 3) int array
    body_points : (nb, 3) float array
    body_faces : (mb, 3) int array
    body_weights : (nb, J) float array or scipy sparse

    Returns
    -------
    weights : (n, J) float64 array or None
        None when the method failed, produced non-finite weights, or left
        rows summing to ~0 (a garment island with no matched vertex).
    info : dict
        ``matched`` (n,) bool array or None, ``failure`` str or None.
    """
    try:
        W, matched = reference.reference_transfer(body_points, body_faces, body_weights,
                                                  garment_points, garment_faces, compiled=True)
    except Exception as exc:  # noqa: BLE001 - a baseline failing is a result, not an error
        log.info("plain method failed: %s", exc)
        return None, {"matched": None, "failure": f"{type(exc).__name__}: {exc}"}
    return _checked(W, matched)


def _checked(W, matched):
    """``(W, info)``, or ``(None, info)`` with the failure when W is unusable."""
    W = np.asarray(W, dtype=np.float64)
    if not np.all(np.isfinite(W)):
        bad = int((~np.isfinite(W)).any(axis=1).sum())
        return None, {"matched": matched, "failure": f"non-finite weights on {bad} vertices"}
    empty = int((np.abs(W.sum(axis=1)) < 0.5).sum())
    if empty:   # islands without a matched vertex come back as zero rows
        return None, {"matched": matched,
                      "failure": f"zero weights on {empty} vertices (islands with no match)"}
    return W, {"matched": matched, "failure": None}


def anchored_plain_weights(garment_points, garment_faces, body_points, body_faces, body_weights,
                           anchor_fraction=ANCHOR_FRACTION):
    """Baseline: the plain method, with an anchor for every piece that has no match.

    Each connected piece of the garment with no matched point gets its
    ``anchor_fraction`` points nearest the body (at least one) fixed to their
    closest-point weights; then the paper's inpainting and smoothing (10 sweeps
    of 0.2) run as in :func:`plain_method_weights`. Points in no face take
    their closest-point weights (the authors' code drops them).

    Parameters
    ----------
    garment_points : (n, 3) float array
    garment_faces : (m, 3) int array
    body_points : (nb, 3) float array
    body_faces : (mb, 3) int array
    body_weights : (nb, J) float array or scipy sparse
    anchor_fraction : float

    Returns
    -------
    weights : (n, J) float64 array or None
        None when the method failed or produced unusable weights.
    info : dict
        ``matched`` (n,) bool array (anchors and points in no face included) or
        None, ``failure`` str or None.
    """
    V, F = reference_matching.as_mesh(garment_points, garment_faces)
    try:
        D = reference_matching.reference_distance(V)
        matched, W_closest = reference_matching.reference_match(body_points, body_faces, body_weights, V, F, D)
        sq_dist = reference_matching.reference_closest_point(*reference_matching.as_mesh(body_points, body_faces),
                                                             V)[0]
        # Points in no face keep their closest-point weights; the rest is solved without them.
        used = np.zeros(len(V), dtype=bool)
        used[F.ravel()] = True
        index = np.cumsum(used) - 1
        V_used, F_used, matched = V[used], index[F], matched[used]
        matched = matched | _piece_anchors(F_used, len(V_used), matched, sq_dist[used], anchor_fraction)
        W = reference.reference_inpaint(V_used, F_used, W_closest[used], matched)
        region = reference.reference_smoothing_region(V_used, F_used, matched, D)
        W_all, matched_all = W_closest.copy(), ~used
        W_all[used], matched_all[used] = reference.reference_smooth(F_used, W, region, compiled=True), matched
    except Exception as exc:  # noqa: BLE001 - a baseline failing is a result, not an error
        log.info("anchored plain method failed: %s", exc)
        return None, {"matched": None, "failure": f"{type(exc).__name__}: {exc}"}
    return _checked(W_all, matched_all)


def _piece_anchors(F, n, matched, sq_dist, fraction):
    """(n,) bool: the points nearest the body of every piece with no matched point."""
    edges = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    graph = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    count, labels = csgraph.connected_components(graph, directed=False)
    anchors = np.zeros(n, dtype=bool)
    has_match = np.bincount(labels, weights=matched, minlength=count) > 0
    for piece in np.flatnonzero(~has_match):
        members = np.flatnonzero(labels == piece)
        nearest = members[np.argsort(sq_dist[members], kind="stable")]
        anchors[nearest[:max(1, int(np.ceil(fraction * members.size)))]] = True
    return anchors


def top_influences(W, K):
    """Weights cut to the K largest per point and renormalised, as a DCC's influence limit does.

    Negative weights (the plain method's biharmonic overshoot) are clipped to
    zero first; a row left with nothing keeps its largest entry.

    Parameters
    ----------
    W : (n, J) float array or None
    K : int
        Influences kept per point; 0 keeps them all (clipped and renormalised).

    Returns
    -------
    (n, J) float64 array or None
        None when ``W`` is None.
    """
    if W is None:
        return None
    W = np.asarray(W, dtype=np.float64)
    out = np.clip(W, 0.0, None)
    if 0 < K < W.shape[1]:
        smallest = np.argpartition(-out, K, axis=1)[:, K:]
        np.put_along_axis(out, smallest, 0.0, axis=1)
    total = out.sum(axis=1, keepdims=True)
    empty = total[:, 0] <= 0
    if empty.any():
        out[empty, np.argmax(W[empty], axis=1)] = 1.0
        total[empty] = 1.0
    return out / total
