"""Rays cast at a mesh: the first face each meets, and which faces a short ray could meet.

Inner layers look for the garment's outer layer behind a point and for a limb in
between; the pull looks for another part of the body behind a point that faces away
from it (:mod:`.layers`).
"""

import igl
import numpy as np

from .matching import face_normals

# Grids for the face culling stay below this many cells (more: no culling).
_MAX_CELLS = 2e7
# Doubled triangle area from which libigl's rays (which miss below 1e-6) need no scaling.
_LEAST_CAST_AREA = 1e-2


class RayTarget:
    """A mesh to cast rays at, with libigl's AABB over it.

    libigl's tree both builds and casts faster than the compiled tree of
    :mod:`.closest_loops` (2M triangles: 1.8 against 3.2 s to build, 0.17
    against 0.32 s for 100k rays), so rays use it at every size.

    libigl misses a triangle whose doubled area (times the cosine of the ray's
    incidence) is below 10⁻⁶ in the mesh's own units: every triangle of a garment of
    a million points in metres. So a mesh of small triangles is cast at scaled up by a
    power of two (:func:`ray_scale`), which rounds nothing.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    tree : igl.AABB, optional
        Already built on (V, F); used where the mesh needs no scaling.
    scale : float, optional
        :func:`ray_scale` of (V, F), where it is known.
    """

    def __init__(self, V, F, tree=None, scale=None):
        self.V = np.ascontiguousarray(V, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64).reshape(-1, 3)
        self.scale = ray_scale(self.V, self.F) if scale is None else scale
        self._V_cast = self.V if self.scale == 1.0 else self.V / self.scale
        if len(self.F) and (tree is None or self.scale != 1.0):
            tree = igl.AABB()
            tree.init(self._V_cast, self.F)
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
        O = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3) / self.scale
        Dir = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
        if len(O) == 0 or len(self.F) == 0:
            return np.full(len(O), -1, dtype=np.int64), np.full(len(O), np.inf)
        face, t, _ = self._tree.intersect_ray_first(self._V_cast, self.F, O, Dir, float(max_t) / self.scale)
        face = np.asarray(face, dtype=np.int64)
        return face, np.where(face >= 0, np.asarray(t, dtype=np.float64) * self.scale, np.inf)


def ray_scale(V, F):
    """The power of two to divide a mesh by so that libigl's rays see its triangles.

    1 where the median triangle's doubled area is at least ``_LEAST_CAST_AREA``;
    otherwise the power of two that brings it to between 1 and 4.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array

    Returns
    -------
    scale : float, a power of two
    """
    if len(F) == 0:
        return 1.0
    doubled = np.median(np.linalg.norm(face_normals(V, F), axis=1))
    if doubled >= _LEAST_CAST_AREA or not doubled > 0:  # a mesh of no area has nothing to see at any scale
        return 1.0
    return float(2.0 ** np.floor(0.5 * np.log2(doubled)))


def entering(target, face, directions):
    """Whether each ray meets its face from the front: enters the mesh there if it is closed.

    Parameters
    ----------
    target : RayTarget
    face : (q,) int array
        The face each ray hit (:meth:`RayTarget.first_hits`), -1 where none.
    directions : (q,3) float array

    Returns
    -------
    (q,) bool array, False where nothing was hit
    """
    struck = face >= 0
    entered = np.zeros(len(face), dtype=bool)
    entered[struck] = np.einsum("ij,ij->i", face_normals(target.V, target.F[face[struck]]), directions[struck]) < 0
    return entered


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


def tilted(directions, turn=0.0):
    """Directions turned by about 1e-3 rad, off any mesh-aligned edge a ray ran along.

    Parameters
    ----------
    directions : (q,3) float array
        Unit directions.
    turn : float
        Which way to tilt, in radians about each direction.

    Returns
    -------
    (q,3) float array of unit directions
    """
    axis = np.eye(3)[np.argmin(np.abs(directions), axis=1)]
    side = np.cross(directions, axis)
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    offset = np.cos(turn) * side + np.sin(turn) * np.cross(directions, side)
    turned = directions + 1e-3 * offset
    return turned / np.linalg.norm(turned, axis=1, keepdims=True)


__all__ = ["RayTarget", "entering", "faces_near", "ray_scale", "tilted"]
