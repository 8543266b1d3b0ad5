"""Inner layers of double-layered garments: matched although their normals fail.

A garment modelled with thickness (a closed hem, a lined bodice) has an inner
layer whose normals face the body: the angle test rejects it, though it lies
on the body and must follow it. Such a point is matched anyway when

* it is in contact with the body (within ``contact_width`` × D, where the pull
  and the smoothing also treat points as lying on it) and its angle test failed:
  an inner layer lies on the body, and a thick piece's inner side standing off it
  (a closed knee pad round a bent knee) tears when it copies the body there;
* its normal opposes the body's within θ (it faces the body), or it lies
  inside the body (the inner layer sinks into it);
* the garment's own outer layer lies behind it: a ray from it along its
  negative normal meets a garment face turned the same way as the ray within
  ``LAYER_REACH`` × D, without entering the body first (a sleeve facing the torso
  has the arm behind it, not a layer);
* that outer layer lies over the same body: the body's weights at the two
  layers' closest points have most of their weight in common. At the crotch of
  loose trousers, a leg's side facing the other thigh can have its own leg's
  far side behind it, over its own thigh; copying the other thigh there tears;
* at least half of its mesh neighbours are matched with it: a lone point that
  copies the body amid inpainted ones makes a spike in the weights.

The same rays say which points facing away from the body wrap another part of it
(:func:`another_part_behind`): the pull leaves those alone.

Measured on the evaluation cases in docs/quality.md.
"""

import numpy as np

from ..settings import TOLERANCES
from . import cleanup, neighbourhood, rays
from .matching import face_normals

#: How far behind a point its outer layer may lie, in D.
LAYER_REACH = 2.0
#: Weight the body beneath an inner layer and beneath its outer layer must share: most of it.
SAME_BODY_SHARE = 0.5
#: Share of a point's mesh neighbours that must be matched for it to be kept.
NEIGHBOUR_SUPPORT = 0.5
# Ways a missed ray is tilted, in turn (radians about it): a third of a turn apart, so
# one of them points onto any sheet whose rim the ray grazes.
_TILT_TURNS = np.arange(3) * (2 * np.pi / 3)


def outer_layer_behind(garment, N, points, reach, body):
    """Whether each point has the garment's outer layer behind it, with no body in between.

    Parameters
    ----------
    garment : RayTarget
        The garment, consistently oriented.
    N : (n,3) float array
        Unit garment vertex normals, oriented like the garment's triangles.
    points : (q,) int array
        Vertices to test.
    reach : float
        Largest distance to the outer layer.
    body : RayTarget

    Returns
    -------
    layered : (q,) bool array
    outer : (q,3) float array
        Where each point's ray meets the outer layer (the point itself where it does not).
    """
    behind = -N[points]
    origins = garment.V[points] + (TOLERANCES.ray_offset * reach) * behind
    layered, missed, t = _layer_behind(garment, body, origins, behind, reach)
    # A ray exactly through a mesh edge can slip between its faces, and one through a rim
    # (a solidified garment's layers have their points in line) may pass either side of it:
    # tilted every way in turn, it meets the layer whichever way a rotation rounds it.
    straight = behind.copy()
    for turn in _TILT_TURNS:
        if not missed.any():
            break
        rows = np.flatnonzero(missed)
        behind[rows] = rays.tilted(straight[rows], turn)
        layered[rows], missed[rows], t[rows] = _layer_behind(garment, body, origins[rows], behind[rows], reach)
    outer = origins + np.where(np.isfinite(t), t, 0.0)[:, None] * behind
    return layered, outer


def _layer_behind(garment, body, origins, directions, reach):
    """(layered, missed, t): an outer garment face first along each ray, no body entered before it."""
    face, t = garment.first_hits(origins, directions, reach)
    hit = face >= 0
    outer = np.zeros(len(origins), dtype=bool)
    outer[hit] = np.einsum("ij,ij->i", face_normals(garment.V, garment.F[face[hit]]), directions[hit]) > 0
    body_face, body_t = body.first_hits(origins, directions, reach)
    # Leaving the body is fine (the point sits inside it); entering it means a limb lies behind.
    entered = rays.entering(body, body_face, directions)
    return outer & ~(entered & (body_t < t)), ~hit, t


def another_part_behind(V, N, points, body, max_distance):
    """Which of ``points`` have a part of the body behind them: a ray along the negative normal enters it.

    A point that faces away from the body part nearest it and has another part
    behind it wraps that other part: a sleeve's underside lies near the torso and
    faces it, with the arm behind. Pulled toward the torso's weights, such a point
    tears the sleeve from the arm when the arm moves, as closest point does.

    Parameters
    ----------
    V : (n,3) float array
    N : (n,3) float array
        Unit vertex normals.
    points : (q,) int array
    body : BodySurface
    max_distance : float
        D; the rays start ``ray_offset`` × D off the points.

    Returns
    -------
    (q,) bool array
    """
    if len(points) == 0:  # the usual fitted garment: no tree built
        return np.zeros(0, dtype=bool)
    directions = -N[points]
    origins = V[points] + (TOLERANCES.ray_offset * max_distance) * directions
    target = body.ray_target()
    face, _ = target.first_hits(origins, directions, np.inf)
    return rays.entering(target, face, directions)


def over_same_body(body, inner_weights, outer_points):
    """Whether the body beneath each outer-layer point is the body beneath its inner layer.

    Parameters
    ----------
    body : BodySurface
    inner_weights : (q,J) scipy.sparse.csr_matrix
        The body's weights at each inner-layer point's closest point.
    outer_points : (q,3) float array

    Returns
    -------
    (q,) bool array: the two have at least ``SAME_BODY_SHARE`` of their weight in common
    """
    _, face, closest = body.closest_points(outer_points)
    outer_weights, _ = body.interpolate(face, body.barycentric(face, closest))
    shared = inner_weights.minimum(outer_weights).sum(axis=1)
    return np.asarray(shared).ravel() >= SAME_BODY_SHARE


def neighbour_support(F, n, matched, points):
    """Share of each point's mesh neighbours that are matched.

    Parameters
    ----------
    F : (m,3) int array
    n : int
        Number of vertices.
    matched : (n,) bool array
    points : (q,) int array
        Distinct vertex ids.

    Returns
    -------
    (q,) float array in [0, 1]; 0 for a point in no face
    """
    is_point = np.zeros(n, dtype=bool)
    is_point[points] = True
    # The adjacency of the faces touching the points holds each of their neighbours once.
    ring = neighbourhood.adjacency(F[is_point[F].any(axis=1)], n)[points]
    degree = np.diff(ring.indptr)
    return (ring @ matched.astype(np.float64)) / np.maximum(degree, 1)


def layered_points(V, F, N, points, body, max_distance):
    """Which of ``points`` have the garment's outer layer behind them, within ``LAYER_REACH`` × D.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
        Consistently oriented triangles.
    N : (n,3) float array
        Unit vertex normals, oriented like ``F``.
    points : (q,) int array
    body : BodySurface
    max_distance : float
        D.

    Returns
    -------
    layered : (q,) bool array
    outer : (q,3) float array, as :func:`outer_layer_behind`'s
    """
    reach = LAYER_REACH * max_distance
    # Coincident faces wound apart (a face listed twice, its patch then oriented across a
    # non-manifold edge) meet a ray at one distance, facing both ways: only the first counts.
    garment = rays.RayTarget(V, cleanup.distinct_faces(F[rays.faces_near(V, F, points, reach)]))
    return outer_layer_behind(garment, N, points, reach, body.ray_target())


def inner_layer_points(V, F, N, m, body, max_distance, max_angle, contact_distance):
    """Vertices to match as an inner layer (see the module docstring).

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
        Consistently oriented triangles.
    N : (n,3) float array
        Unit vertex normals, oriented like ``F``.
    m : dict
        The match of :func:`.matching.match` for these normals (``weights``,
        ``cos``, ``inside``, ``within_distance``, ``within_angle``, ``matched``).
    body : BodySurface
    max_distance : float
        D.
    max_angle : float
        θ in degrees.
    contact_distance : float
        How close to the body a point must be to count as lying on it.

    Returns
    -------
    (k,) int64 array of vertex ids, sorted
    """
    facing_body = -m["cos"] >= np.cos(np.radians(max_angle)) - 1e-12
    defined = np.abs(N).sum(axis=1) > 0  # an undefined normal gives no ray to cast
    in_contact = m["within_distance"] & (m["sq_dist"] <= contact_distance * contact_distance)
    candidates = np.flatnonzero(in_contact & ~m["within_angle"] & (facing_body | m["inside"]) & defined)
    if candidates.size == 0:
        return candidates
    layered, outer = layered_points(V, F, N, candidates, body, max_distance)
    layered[layered] = over_same_body(body, m["weights"][candidates[layered]], outer[layered])
    accepted = candidates[layered]
    if accepted.size == 0:
        return accepted
    matched = m["matched"].copy()
    matched[accepted] = True
    return accepted[neighbour_support(F, len(V), matched, accepted) >= NEIGHBOUR_SUPPORT]
