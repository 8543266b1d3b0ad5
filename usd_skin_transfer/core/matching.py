"""Closest-point matching of garment vertices against the body surface.

A :class:`BodySurface` holds the body's arrays and its search trees, built on
first need and reused for every garment of the character: libigl's AABB for
small garments, the compiled tree of :mod:`.closest_loops` (all cores, GIL
released) for large ones.
"""

import concurrent.futures
import logging

import igl
import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..settings import TOLERANCES
from .native import closest_loops, geometry_loops, jit, weight_loops
from .source_weights import canonical_weights

log = logging.getLogger(__name__)

# Queries per call when a garment is split across threads: igl balances each
# call statically, so far-off queries leave a core idle, and many smaller calls
# on a pool keep every core busy (1M queries: 3.1 -> 2.2 s); the compiled tree
# releases the GIL, so its chunks run truly side by side (1M: 1.4 s).
QUERY_CHUNK = 32_768


def vertex_normals(V, F):
    """Area-weighted vertex normals; vertices in no face of positive area get zero.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int array

    Returns
    -------
    N : (n,3) float64 array
        Unit normals, or zero rows where undefined.
    """
    if jit.worth_it(len(F)):
        N, magnitude = jit.compiled(geometry_loops.face_normal_sums)(
            np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64))
    else:
        N, magnitude = _face_normal_sums(V, F)
    length = np.linalg.norm(N, axis=1, keepdims=True)
    # Opposite faces around a vertex cancel, and faces on collinear points have only
    # rounding for a normal; normalising such a residue would give a random direction
    # (another under a rotation), so such normals count as undefined.
    diagonal = np.linalg.norm(np.ptp(V, axis=0)) if len(V) else 0.0
    degenerate = magnitude <= 2.0 * TOLERANCES.degenerate_area * diagonal * diagonal
    defined = (length[:, 0] > TOLERANCES.normal_cancellation * magnitude) & ~degenerate
    return np.divide(N, length, out=np.zeros_like(N), where=defined[:, None])


def _face_normal_sums(V, F):
    """Per-point sums of face normals (n,3) and of their lengths (n,), in numpy."""
    face_n = face_normals(V, F)
    face_len = np.linalg.norm(face_n, axis=1)
    # bincount adds in input order, corner 0 of every face first: the sums of
    # np.add.at corner by corner, bit for bit, at a fraction of its cost.
    corners = F.T.ravel()
    N = np.stack([np.bincount(corners, np.tile(face_n[:, d], 3), len(V)) for d in range(3)], axis=1).astype(float)
    return N, np.bincount(corners, np.tile(face_len, 3), len(V)).astype(float)


def face_normals(V, F):
    """(m,3) unnormalised face normals, length 2·area (area weighting); no (m,3,3) gather (V (n,3), F (m,3))."""
    first = V[F[:, 0]]
    return np.cross(V[F[:, 1]] - first, V[F[:, 2]] - first)


class BodySurface:
    """The source surface: points, triangles, weights, normals and an AABB tree.

    Parameters
    ----------
    V : (n,3) float array
        Body points, in the same space as the garments.
    F : (m,3) int array
        Triangles.
    W : (n,J) dense array or scipy.sparse matrix
        Body weights; rows should sum to 1.
    """

    def __init__(self, V, F, W):
        self.V = np.ascontiguousarray(V, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        if self.V.ndim != 2 or self.V.shape[1] != 3 or self.F.ndim != 2 or self.F.shape[1] != 3:
            raise InputError("body must be (n,3) points and (m,3) triangles")
        if self.F.size == 0:
            raise InputError("body has no triangles")
        if self.F.min() < 0 or self.F.max() >= len(self.V):
            raise InputError("body triangle indices out of range")
        if not np.all(np.isfinite(self.V)):
            raise InputError("body points contain NaN or infinite values")
        self.W = canonical_weights(self.V, self.F, W)
        self.N = vertex_normals(self.V, self.F)
        self.max_influences = int(max(1, np.diff(self.W.indptr).max(initial=1)))
        self._tree = self._compiled_tree = self._ray_target = None

    @property
    def n_joints(self):
        """Number of weight columns J."""
        return self.W.shape[1]

    def closest_points(self, P):
        """Closest point on the body for each query point.

        Parameters
        ----------
        P : (q,3) float array

        Returns
        -------
        sq_dist : (q,) float64 array
        face : (q,) int64 array
        point : (q,3) float64 array
        """
        P = np.ascontiguousarray(P, dtype=np.float64)
        if len(P) == 0:
            return np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 3))
        if len(P) >= jit.THRESHOLDS.closest_queries or jit.worth_it(len(P)):
            tree = self.compiled_tree()
            query = jit.compiled(closest_loops.closest_on_mesh)
            search = lambda bounds: query(self.V, self.F, *tree, P, *bounds)  # noqa: E731
        else:
            tree = self.igl_tree()
            search = lambda bounds: tree.squared_distance(self.V, self.F, P[bounds[0]:bounds[1]])  # noqa: E731
        chunks = [(start, min(start + QUERY_CHUNK, len(P))) for start in range(0, len(P), QUERY_CHUNK)]
        if len(chunks) <= 2:
            return search((0, len(P)))
        with concurrent.futures.ThreadPoolExecutor(max_workers=jit.thread_count()) as pool:
            parts = list(pool.map(search, chunks))
        return tuple(np.concatenate(column) for column in zip(*parts))

    def igl_tree(self):
        """libigl's AABB of the body (built on first need)."""
        if self._tree is None:
            self._tree = igl.AABB()
            self._tree.init(self.V, self.F)
        return self._tree

    def ray_target(self):
        """The body as a :class:`.rays.RayTarget` (built on first need, sharing :meth:`igl_tree` where it can)."""
        if self._ray_target is None:
            from .rays import RayTarget, ray_scale  # rays measures faces with this module's face_normals

            scale = ray_scale(self.V, self.F)
            self._ray_target = RayTarget(self.V, self.F, self.igl_tree() if scale == 1.0 else None, scale)
        return self._ray_target

    def compiled_tree(self):
        """The compiled tree of :func:`.closest_loops.bvh_nodes` (built on first need)."""
        if self._compiled_tree is None:
            self._compiled_tree = jit.compiled(closest_loops.bvh_nodes)(self.V, self.F, closest_loops.LEAF_SIZE)
        return self._compiled_tree

    def barycentric(self, face, point):
        """Barycentric coordinates of ``point`` in body triangle ``face``.

        Parameters
        ----------
        face : (q,) int array
        point : (q,3) float array

        Returns
        -------
        bary : (q,3) float64 array, rows sum to 1, entries clipped to [0, 1]
        """
        T = self.F[face]
        if jit.worth_it(len(face)):
            return jit.compiled(geometry_loops.clipped_barycentric)(np.ascontiguousarray(point, dtype=np.float64),
                                                                 self.V, np.ascontiguousarray(T))
        bary = igl.barycentric_coordinates(
            np.ascontiguousarray(point), self.V[T[:, 0]], self.V[T[:, 1]], self.V[T[:, 2]]
        )
        # Degenerate body triangles give NaN coordinates: fall back to the first corner.
        bad = ~np.all(np.isfinite(bary), axis=1)
        bary[bad] = (1.0, 0.0, 0.0)
        np.clip(bary, 0.0, 1.0, out=bary)
        return bary / bary.sum(axis=1, keepdims=True)

    def interpolate(self, face, bary):
        """Body weights and normals interpolated at surface points.

        Parameters
        ----------
        face : (q,) int array
        bary : (q,3) float array

        Returns
        -------
        weights : (q,J) scipy.sparse.csr_matrix
        normals : (q,3) float64 array, unit or zero
        """
        q = len(face)
        T = self.F[face]
        if jit.worth_it(q):  # one pass each, no (q,nb) matrix
            W, bary = self.W, np.ascontiguousarray(bary, dtype=np.float64)
            arrays = jit.compiled(weight_loops.blend_rows)(T, bary, W.indptr, W.indices, W.data, W.shape[1])
            normals = jit.compiled(geometry_loops.blend_normals)(T, bary, self.N)
            return sp.csr_matrix(arrays[::-1], shape=(q, W.shape[1])), normals
        pick = sp.csr_matrix((bary.ravel(), (np.repeat(np.arange(q), 3), T.ravel())), shape=(q, len(self.V)))
        weights = (pick @ self.W).tocsr()
        normals = np.einsum("qk,qkd->qd", bary, self.N[T])
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
        return weights, normals


def match(body, V_garment, N_garment, max_distance, max_angle, allow_flipped):
    """Closest-point match of every garment vertex against the body.

    Parameters
    ----------
    body : BodySurface
    V_garment : (n,3) float array
    N_garment : (n,3) float array
        Unit garment vertex normals (zero where undefined: never matched by angle).
    max_distance : float
        D, in the garment's units.
    max_angle : float
        θ in degrees.
    allow_flipped : bool
        Accept normals pointing the opposite way.

    Returns
    -------
    result : dict with
        ``weights`` (n,J) csr interpolated body weights, ``sq_dist`` (n,),
        ``cos`` (n,) cosine between normals, ``within_distance`` (n,) bool,
        ``within_angle`` (n,) bool, ``matched`` (n,) bool, ``inside`` (n,) bool:
        behind the body surface (on the far side of its normal at the closest point).
    """
    sq_dist, face, point = body.closest_points(V_garment)
    bary = body.barycentric(face, point)
    weights, body_normals = body.interpolate(face, bary)
    cos = normal_cosines(N_garment, body_normals)
    within_distance = sq_dist <= max_distance * max_distance
    within_angle = angle_ok(cos, N_garment, body_normals, max_angle, allow_flipped)
    return {
        "weights": weights,
        "sq_dist": sq_dist,
        "cos": cos,
        "within_distance": within_distance,
        "within_angle": within_angle,
        "matched": within_distance & within_angle,
        "inside": np.einsum("ij,ij->i", V_garment - point, body_normals) < 0,
    }


def normal_cosines(N_a, N_b):
    """Cosine between each pair of unit normals, exactly 0 within ``TOLERANCES.right_angle`` of a right angle.

    Parameters
    ----------
    N_a, N_b : (n,3) float arrays

    Returns
    -------
    cos : (n,) float array
    """
    cos = np.einsum("ij,ij->i", N_a, N_b)
    # Its sign decides a piece's winding: a right angle's must not be rounding's.
    cos[np.abs(cos) < TOLERANCES.right_angle] = 0.0
    return cos


def angle_ok(cos, N_a, N_b, max_angle, allow_flipped):
    """Whether the angle between two unit normals passes the test.

    Parameters
    ----------
    cos : (n,) float array
    N_a, N_b : (n,3) float arrays
        Used only to reject zero (undefined) normals.
    max_angle : float
        Degrees.
    allow_flipped : bool

    Returns
    -------
    ok : (n,) bool array
    """
    defined = (np.abs(N_a).sum(axis=1) > 0) & (np.abs(N_b).sum(axis=1) > 0)
    value = np.abs(cos) if allow_flipped else cos
    # Compare cosines rather than arccos: no NaN from rounding past ±1.
    return defined & (value >= np.cos(np.radians(max_angle)) - 1e-12)
