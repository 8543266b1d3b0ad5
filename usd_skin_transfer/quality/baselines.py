"""The two baselines our weights are compared with.

* :func:`closest_point_weights` copies the body's weights at the closest body
  surface point (what a naive transfer does);
* :func:`plain_method_weights` runs the paper's plain method with its sample's
  defaults and no fallbacks, via :mod:`usd_skin_transfer.quality.reference`.
"""

import logging

import numpy as np

from . import reference, reference_matching

log = logging.getLogger(__name__)


def closest_point_weights(garment_points, body_points, body_faces, body_weights):
    """Baseline: copy the body's weights at the closest body surface point.

    Parameters
    ----------
    garment_points : (n, 3) float array
    body_points : (nb, 3) float array
    body_faces : (mb, 3) int array
    body_weights : (nb, J) float array or scipy sparse

    Returns
    -------
    (n, J) float64 array
        Barycentric blend of the closest triangle's vertex weights.
    """
    F = np.asarray(body_faces, dtype=np.int64)
    _, tri, bary = reference_matching.reference_closest_point(body_points, F, garment_points)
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
                                                  garment_points, garment_faces)
    except Exception as exc:  # noqa: BLE001 - a baseline failing is a result, not an error
        log.info("plain method failed: %s", exc)
        return None, {"matched": None, "failure": f"{type(exc).__name__}: {exc}"}
    W = np.asarray(W, dtype=np.float64)
    if not np.all(np.isfinite(W)):
        bad = int((~np.isfinite(W)).any(axis=1).sum())
        return None, {"matched": matched, "failure": f"non-finite weights on {bad} vertices"}
    empty = int((np.abs(W.sum(axis=1)) < 0.5).sum())
    if empty:   # islands without a matched vertex come back as zero rows
        return None, {"matched": matched,
                      "failure": f"zero weights on {empty} vertices (islands with no match)"}
    return W, {"matched": matched, "failure": None}


__all__ = ["closest_point_weights", "plain_method_weights"]
