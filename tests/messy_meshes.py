"""Garments as real assets send them: each defect one function, for property tests.

Every function takes a ``numpy.random.Generator`` and ``(V, F)`` and returns a
new ``(V, F)`` with that defect added; none of them makes the mesh invalid
(every index is in range, every point finite).
"""

import numpy as np

from meshes import body_weights, grid_tube
from usd_skin_transfer.core.geometry import split_in_four


def _diagonal(V):
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def slivers(rng, V, F):
    """Corners moved onto the opposite edge, 1e-6 to 1e-13 of the size off it: slivers and needles."""
    V = V.copy()
    for f in rng.choice(len(F), min(len(F), int(rng.integers(1, 6))), replace=False):
        a, b, c = F[f]
        t = rng.random()
        V[c] = V[a] * (1 - t) + V[b] * t + rng.normal(size=3) * _diagonal(V) * 10.0 ** -rng.integers(6, 14)
    return V, F


def needle_fan(rng, V, F):
    """A fan of triangles around a cluster of points within 1e-5 to 1e-8 of the size of one point."""
    f = rng.integers(len(F))
    a, b, c = F[f]
    k = int(rng.integers(3, 12))
    start = len(V)
    V = np.vstack([V, V[a] + rng.normal(size=(k, 3)) * _diagonal(V) * 10.0 ** -rng.integers(5, 9)])
    fan = [[a, start + i, start + (i + 1) % k] for i in range(k)]
    return V, np.vstack([F, fan, [[start, b, c]]])


def zero_area_faces(rng, V, F):
    """A face on three collinear points (a new one at an edge's midpoint)."""
    a, b, _ = F[rng.integers(len(F))]
    V = np.vstack([V, (V[a] + V[b]) / 2])
    return V, np.vstack([F, [[a, len(V) - 1, b]]])


def nonmanifold_edges(rng, V, F):
    """Fins: a third face on existing edges."""
    for f in rng.choice(len(F), min(len(F), int(rng.integers(1, 7))), replace=False):
        a, b, _ = F[f]
        V = np.vstack([V, (V[a] + V[b]) / 2 + rng.normal(size=3) * _diagonal(V) * 0.05])
        F = np.vstack([F, [[a, b, len(V) - 1]]])
    return V, F


def bowtie(rng, V, F):
    """A triangle joined to the garment at one vertex only."""
    v = rng.integers(len(V))
    V = np.vstack([V, V[v] + rng.normal(size=(2, 3)) * _diagonal(V) * 0.05])
    return V, np.vstack([F, [[v, len(V) - 2, len(V) - 1]]])


def welded_patch_inside_out(rng, V, F):
    """A patch off the garment (a buckle), wound the other way and welded to it at one point.

    The faces around a random point, copied on their own points 1 to 3 % of the size
    outwards, reversed, one corner of the copy replaced by a point of the garment (the
    copy's own point there is left in no face): a piece whose two patches meet only
    there, and are wound against each other.
    """
    v = F.ravel()[rng.integers(F.size)]  # a point in a face: a loose one has no faces around it
    around = np.flatnonzero((F == v).any(axis=1))
    used, patch = np.unique(F[around], return_inverse=True)
    out = V[used] - V.mean(axis=0)
    out *= _diagonal(V) * (0.01 + 0.02 * rng.random()) / (np.linalg.norm(out, axis=1, keepdims=True) + 1e-30)
    patch = patch.reshape(-1, 3)[:, ::-1] + len(V)
    weld = patch.ravel()[rng.integers(patch.size)]
    patch[patch == weld] = int(used[weld - len(V)])  # that corner is the garment's own point
    return np.vstack([V, V[used] + out]), np.vstack([F, patch])


def duplicated_points(rng, V, F):
    """Exact copies of points, some of them used by faces in place of the original (unwelded seams)."""
    F = F.copy()
    src = rng.choice(len(V), int(rng.integers(1, 10)))
    start = len(V)
    V = np.vstack([V, V[src]])
    for i, s in enumerate(src):
        hits = np.flatnonzero((F == s).any(axis=1))
        if hits.size:
            f = rng.choice(hits)
            F[f][F[f] == s] = start + i
    return V, F


def coincident_faces(rng, V, F):
    """Faces listed twice."""
    return V, np.vstack([F, F[rng.choice(len(F), min(len(F), int(rng.integers(1, 20))))]])


def double_sided_faces(rng, V, F):
    """Faces repeated with the opposite winding, on the same points."""
    pick = rng.choice(len(F), int(rng.integers(1, len(F) + 1)))
    return V, np.vstack([F, F[pick][:, ::-1]])


def double_sided_shell(rng, V, F):
    """The whole surface again, wound the other way, on its own points (coincident, or 1e-3 to 1e-7 inwards)."""
    offset = 0.0 if rng.random() < 0.5 else _diagonal(V) * 10.0 ** -rng.integers(3, 8)
    N = V - V.mean(axis=0)
    N /= np.linalg.norm(N, axis=1, keepdims=True) + 1e-30
    return np.vstack([V, V - offset * N]), np.vstack([F, F[:, ::-1] + len(V)])


def back_shell_of_its_own(rng, V, F):
    """A patch of up to 100 faces again behind the surface, wound the other way and meshed on its own (split once),
    1e-3 to 1e-7 inwards."""
    centres = V[F].mean(axis=1)
    patch = np.argsort(np.linalg.norm(centres - centres[rng.integers(len(F))], axis=1))[:int(rng.integers(1, 101))]
    used, local = np.unique(F[patch], return_inverse=True)
    Vs, Fs, _ = split_in_four(V[used], local.reshape(-1, 3))  # libigl's upsample crashes on non-manifold input
    offset = _diagonal(V) * 10.0 ** -rng.integers(3, 8)
    N = Vs - V.mean(axis=0)
    N /= np.linalg.norm(N, axis=1, keepdims=True) + 1e-30
    return np.vstack([V, Vs - offset * N]), np.vstack([F, Fs[:, ::-1] + len(V)])


def tiny_pieces(rng, V, F):
    """Separate small triangles (buttons, hair cards, a badly modelled buckle), near or far."""
    for _ in range(int(rng.integers(1, 8))):
        centre = V[rng.integers(len(V))] + rng.normal(size=3) * _diagonal(V) * (0.02 if rng.random() < 0.5 else 1.0)
        V = np.vstack([V, centre + rng.normal(size=(3, 3)) * _diagonal(V) * 10.0 ** -rng.integers(2, 6)])
        F = np.vstack([F, [np.arange(len(V) - 3, len(V))]])
    return V, F


def loose_points(rng, V, F):
    """Points in no face."""
    return np.vstack([V, V[rng.integers(len(V))] + rng.normal(size=(3, 3)) * _diagonal(V) * 0.01]), F


def flipped_faces(rng, V, F):
    """A random share of the faces wound the other way."""
    F = F.copy()
    flip = rng.random(len(F)) < rng.random()
    F[flip] = F[flip, ::-1]
    return V, F


def moved_off(rng, V, F):
    """The whole garment moved up to 0.3 off the body, so few or none of its points match."""
    return V + np.array([0.0, 0.0, 0.3 * rng.random()]), F


DEFECTS = (slivers, needle_fan, zero_area_faces, nonmanifold_edges, bowtie, welded_patch_inside_out, duplicated_points,
           coincident_faces, double_sided_faces, double_sided_shell, back_shell_of_its_own, tiny_pieces, loose_points,
           flipped_faces, moved_off)


def messy_garment(seed, defects):
    """A tube garment of random size around the unit body tube, with ``defects`` applied in order.

    Returns
    -------
    V : (n,3) float64 array
    F : (m,3) int64 array
    """
    rng = np.random.default_rng(seed)
    V, F = grid_tube(int(rng.integers(6, 30)), int(rng.integers(3, 20)), 0.16 + 0.1 * rng.random(),
                     0.2 + 0.6 * rng.random(), flare=0.3 * rng.random(), y0=0.3 * rng.random())
    for defect in defects:
        V, F = defect(rng, V, F)
    return np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)


def messy_body(seed, defects, unpainted=0.0):
    """The 24 × 24 body tube with ``defects`` applied and a share of its points left unweighted.

    Returns
    -------
    V : (n,3) float64 array
    F : (m,3) int64 array
    W : (n,4) float64 array
        Smooth weights along Y; rows of the ``unpainted`` share (at random) all zero.
    """
    rng = np.random.default_rng(seed)
    V, F = grid_tube(24, 24, 0.15, 1.0)
    for defect in defects:
        V, F = defect(rng, V, F)
    W = body_weights(V)
    W[rng.random(len(W)) < unpainted] = 0.0
    return np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64), W
