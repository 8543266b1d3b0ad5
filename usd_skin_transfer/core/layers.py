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

Measured on the evaluation cases in docs/quality.md.
"""

import igl
import numpy as np

from . import neighbourhood
from .matching import face_normals
from ..settings import TOLERANCES

#: How far behind a point its outer layer may lie, in D.
LAYER_REACH = 2.0
#: Weight the body beneath an inner layer and beneath its outer layer must share: most of it.
SAME_BODY_SHARE = 0.5
#: Share of a point's mesh neighbours that must be matched for it to be kept.
NEIGHBOUR_SUPPORT = 0.5
# Grids for the face culling stay below this many cells (more: no culling).
_MAX_CELLS = 2e7


class RayTarget:
    """A mesh to cast rays at, with libigl's AABB over it.

    libigl's tree both builds and casts faster than the compiled tree of
    :mod:`.closest_loops` (2M triangles: 1.8 against 3.2 s to build, 0.17
    against 0.32 s for 100k rays), so rays use it at every size.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    tree : igl.AABB, optional
        Already built on (V, F).
    """

    def __init__(self, V, F, tree=None):
        self.V = np.ascontiguousarray(V, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64).reshape(-1, 3)
        if tree is None and len(self.F):
            tree = igl.AABB()
            tree.init(self.V, self.F)
        self._tree = tree

    def first_hits(self, origins, directions, max_t):
        """First face each ray hits within ``max_t``.

        Parameters
        ----------
        origins, directions : (q,3) float arrays
            Directions need not be unit; ``t`` is in their units.
        max_t : float

        Returns
        -------
        face : (q,) int64 array, -1 where nothing is hit
        t : (q,) float64 array, inf where nothing is hit
        """
        O = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
        Dir = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
        if len(O) == 0 or len(self.F) == 0:
            return np.full(len(O), -1, dtype=np.int64), np.full(len(O), np.inf)
        face, t, _ = self._tree.intersect_ray_first(self.V, self.F, O, Dir, float(max_t))
        face = np.asarray(face, dtype=np.int64)
        return face, np.where(face >= 0, np.asarray(t, dtype=np.float64), np.inf)


def faces_near(V, F, points, radius):
    """Triangles that a segment of length ``radius`` from one of ``points`` could meet.

    A coarse grid test, so it may keep more but never fewer: the tree over a
    garment is built only where rays are cast (2M triangles: 1.8 s for all).

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    points : (q,) int array
    radius : float

    Returns
    -------
    (k,) int64 array of face ids, sorted
    """
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    # On each axis a triangle lies within its longest edge's extent of its first corner.
    extent = max(np.abs(A - B).max(initial=0.0), np.abs(B - C).max(initial=0.0), np.abs(C - A).max(initial=0.0))
    cell = float(radius) + extent
    origin = V.min(axis=0)
    shape = np.floor((V.max(axis=0) - origin) / cell) + 3 if cell > 0 else None
    if shape is None or not np.all(np.isfinite(shape)) or np.prod(shape) > _MAX_CELLS:
        return np.arange(len(F))
    cell_of = tuple((np.floor((V - origin) / cell).astype(np.int64) + 1).T)  # a margin of one cell
    marked = np.zeros(shape.astype(np.int64), dtype=bool)
    marked[tuple(axis[points] for axis in cell_of)] = True
    for axis in range(3):  # a reachable corner lies within one cell of a point's, on every axis
        marked = marked | np.roll(marked, 1, axis) | np.roll(marked, -1, axis)
    return np.flatnonzero(marked[cell_of][F[:, 0]])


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
    if missed.any():  # a ray exactly through a mesh edge can slip between its faces: tilt it once
        tilted = _tilted(behind[missed])
        layered[missed], _, t_tilted = _layer_behind(garment, body, origins[missed], tilted, reach)
        behind[missed], t[missed] = tilted, t_tilted
    outer = origins + np.where(np.isfinite(t), t, 0.0)[:, None] * behind
    return layered, outer


def _tilted(directions):
    """Directions turned by about 1e-3 rad, off any mesh-aligned edge a ray ran along."""
    axis = np.eye(3)[np.argmin(np.abs(directions), axis=1)]
    side = np.cross(directions, axis)
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    turned = directions + 1e-3 * side
    return turned / np.linalg.norm(turned, axis=1, keepdims=True)


def _layer_behind(garment, body, origins, directions, reach):
    """(layered, missed, t): an outer garment face first along each ray, no body entered before it."""
    face, t = garment.first_hits(origins, directions, reach)
    hit = face >= 0
    outer = np.zeros(len(origins), dtype=bool)
    outer[hit] = np.einsum("ij,ij->i", face_normals(garment.V, garment.F[face[hit]]), directions[hit]) > 0
    body_face, body_t = body.first_hits(origins, directions, reach)
    struck = body_face >= 0
    entered = np.zeros(len(origins), dtype=bool)
    # Leaving the body is fine (the point sits inside it); entering it means a limb lies behind.
    entered[struck] = np.einsum("ij,ij->i", face_normals(body.V, body.F[body_face[struck]]),
                                directions[struck]) < 0
    return outer & ~(entered & (body_t < t)), ~hit, t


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
    garment = RayTarget(V, F[faces_near(V, F, points, reach)])
    return outer_layer_behind(garment, N, points, reach, RayTarget(body.V, body.F, body.igl_tree()))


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
