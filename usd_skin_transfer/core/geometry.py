"""Mesh arrays: validation, triangulation, winding, transforms and edges (pure numpy).

USD meshes arrive as ``faceVertexCounts`` / ``faceVertexIndices`` polygons; the
numeric core works on triangles, so everything polygonal is reduced here once.
Matrices follow Gf's row-vector convention: ``p' = p @ M[:3, :3] + M[3, :3]``.
"""

import logging

import numpy as np

from ..errors import MeshError, prim_message

logger = logging.getLogger(__name__)


def validate_topology(n_points, face_counts, face_indices, path, *, hole_indices=()):
    """Check that polygon arrays describe a mesh over ``n_points`` points.

    Parameters
    ----------
    n_points : int
        Number of points of the mesh.
    face_counts : (f,) array_like of int
        ``faceVertexCounts``.
    face_indices : (sum(face_counts),) array_like of int
        ``faceVertexIndices``.
    path : str
        Prim path used in error messages.
    hole_indices : (h,) array_like of int, optional
        ``holeIndices``; each must name a face.

    Raises
    ------
    MeshError
        Negative counts, counts not adding up to the number of indices, point
        indices outside ``[0, n_points)`` or hole indices outside ``[0, f)``.
    """
    counts = np.asarray(face_counts, np.int64).ravel()
    indices = np.asarray(face_indices, np.int64).ravel()
    holes = np.asarray(hole_indices, np.int64).ravel()
    if counts.size and counts.min() < 0:
        bad = np.flatnonzero(counts < 0)
        raise MeshError(prim_message(path, (
            f"{bad.size} negative faceVertexCounts (first at face {bad[0]}: {counts[bad[0]]})")))
    total = int(counts.sum())
    if total != indices.size:
        raise MeshError(prim_message(path, (
            f"faceVertexCounts add up to {total} but faceVertexIndices has {indices.size} entries")))
    if indices.size and (indices.min() < 0 or indices.max() >= n_points):
        bad = np.flatnonzero((indices < 0) | (indices >= n_points))
        raise MeshError(prim_message(path, (
            f"{bad.size} faceVertexIndices outside [0, {n_points}) "
            f"(first: {indices[bad[0]]} at position {bad[0]})")))
    if holes.size and (holes.min() < 0 or holes.max() >= counts.size):
        raise MeshError(prim_message(path, (
            f"holeIndices must name faces in [0, {counts.size}), got {holes.min()}..{holes.max()}")))


def validate_points(points, path):
    """Check that ``points`` is an (n, 3) array of finite numbers.

    Parameters
    ----------
    points : (n, 3) array_like of float
    path : str
        Prim path used in error messages.

    Raises
    ------
    MeshError
        Wrong shape, or NaN / infinite coordinates (message says how many points).
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise MeshError(prim_message(path, f"points must have shape (n, 3), got {pts.shape}"))
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise MeshError(prim_message(path, (
            f"{int(bad.sum())} of {len(pts)} points are NaN or infinite (first: point {first})")))


#: Polygons with more sides than this are cut into a strip, not a fan: a fan's first
#: point joins every other, and the bi-Laplacian ties all of its neighbours to one
#: another, so a 10,000-sided cap would cost a dense 10,000² block.
FAN_SIDES = 16


def triangulate(face_counts, face_indices, hole_indices=()):
    """Fan-triangulate polygons: face ``(v0, v1, ..., vk)`` → ``(v0, vi, vi+1)``;
    beyond :data:`FAN_SIDES` sides, a strip zigzagging between both ends.

    Faces with fewer than 3 vertices and faces listed in ``hole_indices`` are
    skipped (their points stay). Concave n-gons may fold; that is acceptable
    for closest-point queries and Laplacians. Inputs are assumed valid
    (see :func:`validate_topology`).

    Parameters
    ----------
    face_counts : (f,) array_like of int
    face_indices : (sum(face_counts),) array_like of int
    hole_indices : (h,) array_like of int, optional

    Returns
    -------
    triangles : (m, 3) int64
        Same winding as the polygons; ``m = sum(max(c - 2, 0))`` over kept faces.
    """
    counts = np.asarray(face_counts, np.int64).ravel()
    indices = np.asarray(face_indices, np.int64).ravel()
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    keep = counts >= 3
    holes = np.asarray(hole_indices, np.int64).ravel()
    if holes.size:
        keep[holes] = False
    n_dropped = int((counts < 3).sum())
    if n_dropped:
        logger.debug("skipped %d faces with fewer than 3 vertices", n_dropped)
    n_tris = counts[keep] - 2
    if n_tris.size == 0:
        return np.zeros((0, 3), np.int64)
    first = np.repeat(starts[keep], n_tris)
    sides = np.repeat(counts[keep], n_tris)
    # position of each triangle inside its polygon: 0, 1, ..., c - 3
    i = np.arange(first.size) - np.repeat(np.cumsum(n_tris) - n_tris, n_tris)
    corners = np.stack([i + 1, i + 2], axis=1)  # the fan's (v0, v_i+1, v_i+2)
    zero = np.zeros_like(i)
    strip = sides > FAN_SIDES
    if strip.any():
        # Vertices in the order 0, 1, c-1, 2, c-2, ...; every other triangle turned back.
        j = np.stack([i, i + 1, i + 2], axis=1)[strip]
        c = sides[strip, None]
        order = np.where(j % 2 == 1, (j + 1) // 2, (c - j // 2) % c)
        odd = (i[strip] % 2 == 1)
        order[odd] = order[odd][:, [0, 2, 1]]
        zero[strip], corners[strip] = order[:, 0], order[:, 1:]
    return np.stack([indices[first + zero], indices[first + corners[:, 0]],
                     indices[first + corners[:, 1]]], axis=1)


def flip_winding(triangles):
    """Reverse the winding of every triangle.

    Parameters
    ----------
    triangles : (m, 3) int

    Returns
    -------
    flipped : (m, 3) int64, ``(a, b, c)`` → ``(a, c, b)``
    """
    tris = np.asarray(triangles, np.int64)
    return tris[:, [0, 2, 1]]


def transform_points(points, matrix):
    """Apply a row-vector affine 4x4 matrix (Gf convention) to points.

    Parameters
    ----------
    points : (n, 3) array_like of float
    matrix : (4, 4) array_like of float
        ``p' = p @ M[:3, :3] + M[3, :3]``; ``np.asarray(Gf.Matrix4d)`` fits as is.

    Returns
    -------
    transformed : (n, 3) float64
    """
    m = np.asarray(matrix, np.float64)
    return np.asarray(points, np.float64) @ m[:3, :3] + m[3, :3]


def mesh_edges(faces):
    """Unique undirected edges of a triangle mesh.

    Parameters
    ----------
    faces : (m, 3) int array

    Returns
    -------
    edges : (E, 2) int64 array
        Sorted vertex pairs.
    face_edges : (m, 3) int64 array
        Index into ``edges`` of the edges (v0 v1, v1 v2, v2 v0) of each face.
    """
    F = np.asarray(faces, dtype=np.int64)
    half = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    edges, inverse = np.unique(half, axis=0, return_inverse=True)
    return edges, inverse.reshape(-1, 3)


def split_in_four(points, faces):
    """Every triangle split into four at its edge midpoints; the surface does not move.

    Any mesh: edges shared by three faces or more are split once, for all of them.

    Parameters
    ----------
    points : (n, 3) float array
    faces : (m, 3) int array

    Returns
    -------
    points : (n + E, 3) float64 array
        The originals first, then the midpoint of each of :func:`mesh_edges`'s edges.
    faces : (4m, 3) int64 array
        Wound as the faces they split.
    edges : (E, 2) int64 array
        The edge each new point halves, in their order.
    """
    P = np.asarray(points, dtype=np.float64)
    edges, face_edges = mesh_edges(faces)
    a, b, c = np.asarray(faces, dtype=np.int64).T
    mc, ma, mb = (len(P) + face_edges).T  # the midpoints of v0 v1, v1 v2 and v2 v0
    new_faces = np.vstack([np.column_stack(t) for t in ((a, mc, mb), (b, ma, mc), (c, mb, ma), (ma, mb, mc))])
    return np.vstack([P, 0.5 * (P[edges[:, 0]] + P[edges[:, 1]])]), new_faces, edges
