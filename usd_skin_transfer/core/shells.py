"""Back shells: cloth modelled to render from both sides, its back a separate piece.

Real-time assets often give a garment a second copy of its surface, wound the
other way, on points of its own and a hair's breadth behind the first (the
back faces). Solved as a piece of its own it gets weights of its own: its normals
face the body where the front's face away, it matches elsewhere, and the front's
inner-layer rays meet it. Posed, the two surfaces then part and poke through each
other. A piece that lies on another piece, facing the other way, is that piece's
back shell: it is left out of the solve and takes its front's final weights, so the
two move as one. A back that copies its front face for face takes each twin point's
weights; one meshed on its own takes the front's weights interpolated where it lies
on the front (its closest point there), since a nearest point's copy would be
piecewise constant over it and tear it where the copied point changes.

Coincident shells (the same points) are welded before this; this is the case of a
shell offset from its front.
"""

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from . import cleanup
from .matching import BodySurface

#: How far a back shell may lie from its front, in D.
SHELL_GAP = 0.1
#: Share of a piece's points that must lie within the gap of the front, facing the other way.
SHELL_COVER = 0.9
# Points of a piece that look for the pieces near it.
_SAMPLES = 8


def front_points(V, N, labels, count, max_distance):
    """For every point of a back shell, its front's nearest point.

    Pieces are taken largest first (among equals, the one facing out first); a piece whose points
    lie, at least ``SHELL_COVER`` of them, within ``SHELL_GAP`` × D of one piece
    already kept, with normals facing the other way, is that piece's back shell. The
    pieces compared are those near a few points of each (a back shell lies on its
    front everywhere), so a garment of thousands of hair cards costs one tree.

    Parameters
    ----------
    V : (n,3) float array
    N : (n,3) float array
        Unit vertex normals of the consistently wound faces.
    labels : (n,) int array
        Piece of every vertex (:func:`.cleanup.vertex_components`), -1 for a point in no face.
    count : int
    max_distance : float
        D.

    Returns
    -------
    (n,) int64 array: the front point of each back-shell point, -1 elsewhere
    """
    front = np.full(len(V), -1, dtype=np.int64)
    if count < 2:  # the usual garment: one piece, nothing to compare
        return front
    gap = SHELL_GAP * max_distance
    members = cleanup.piece_members(labels)
    sizes = np.array([m.size for m in members])
    candidates = _neighbouring_pieces(V, N, labels, members, sizes, gap)
    rank = np.empty(count, dtype=np.int64)
    rank[np.lexsort((np.arange(count), -_outwardness(V, N, labels, count), -sizes))] = np.arange(count)
    kept, trees = np.zeros(count, dtype=bool), {}
    for p in np.argsort(rank):
        fronts = [q for q in candidates[p] if kept[q] and rank[q] < rank[p]]
        fronts = sorted(fronts, key=rank.__getitem__)
        twin = _lying_on(V, N, members[p], fronts, members, trees, gap) if fronts else None
        if twin is None:
            kept[p] = True
        else:
            front[members[p]] = twin
    return front


def _outwardness(V, N, labels, count):
    """(count,) how far each piece's normals point away from the garment's centre, on average.

    Of a shell and its back, which have as many points, the front is the one facing
    out: a choice the points' order does not make.
    """
    face_on = labels >= 0
    away = np.einsum("ij,ij->i", V[face_on] - V.mean(axis=0), N[face_on])
    return np.bincount(labels[face_on], weights=away, minlength=count) / np.maximum(
        np.bincount(labels[face_on], minlength=count), 1)


def _neighbouring_pieces(V, N, labels, members, sizes, gap):
    """For every piece, the other pieces it may lie on: within ``gap`` of enough of its
    sample points, facing the other way there.

    A back shell lies on its front at nearly every point, so a few points spread over
    it find the front; one tree over all points serves every piece.
    """
    k = np.minimum(sizes, _SAMPLES)
    owner = np.repeat(np.arange(len(members)), k)
    step = np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)  # 0..k-1 within each piece
    order = np.concatenate(members)
    at = np.repeat(np.cumsum(sizes) - sizes, k) + step * (np.repeat(sizes, k) - 1) // np.maximum(np.repeat(k, k) - 1, 1)
    sampled = order[at]
    found = cKDTree(V).query_ball_point(V[sampled], gap)
    hits = np.fromiter((len(f) for f in found), dtype=np.int64, count=len(found))
    hit = np.fromiter((i for f in found for i in f), dtype=np.int64, count=int(hits.sum()))
    sample = np.repeat(np.arange(len(found)), hits)
    facing_away = np.einsum("ij,ij->i", N[sampled[sample]], N[hit]) < 0
    count = len(members)

    def piece_pairs(sample, hit):  # each sample counts once for each piece it finds
        found_by = np.unique(sample * count + labels[hit])
        return np.unique(owner[found_by // count] * count + found_by % count, return_counts=True)

    pairs, _ = piece_pairs(sample, hit)
    facing_pairs, facing_samples = piece_pairs(sample[facing_away], hit[facing_away])
    samples_near = np.zeros(len(pairs), dtype=np.int64)
    samples_near[np.searchsorted(pairs, facing_pairs)] = facing_samples
    p, q = pairs // count, pairs % count
    # A back has SHELL_COVER of its points near its front, so at least this many of its
    # samples, whatever the others do: neighbours that touch it at a rim (hair cards side
    # by side) are no candidates, and no tree is built for them.
    needed = np.ceil(SHELL_COVER * sizes) - (sizes - k)
    keep = (q != p) & (samples_near >= needed[p])
    near = [[] for _ in members]
    for a, b in zip(p[keep].tolist(), q[keep].tolist()):
        near[a].append(b)
    return near


def _lying_on(V, N, points, fronts, members, trees, gap):
    """The front's nearest point to each of ``points``, for the first of ``fronts`` they lie on; or None."""
    for q in fronts:
        if q not in trees:
            trees[q] = cKDTree(V[members[q]])
        dist, nearest = trees[q].query(V[points], distance_upper_bound=gap)
        near = np.isfinite(dist)
        twin = members[q][np.minimum(nearest, len(members[q]) - 1)]
        facing_away = near & (np.einsum("ij,ij->i", N[points], N[twin]) < 0)
        if np.count_nonzero(facing_away) >= SHELL_COVER * len(points):
            if not near.all():  # a rim beyond the gap still takes its nearest front point
                twin[~near] = members[q][trees[q].query(V[points[~near]])[1]]
            return twin
    return None


def copied_backs(F_back, front, F_front, labels, count):
    """Which back-shell points belong to a back that copies its front face for face.

    Parameters
    ----------
    F_back : (b,3) int array
        The back shells' faces.
    front : (n,) int array
        :func:`front_points`: each back point's front twin, -1 elsewhere.
    F_front : (m,3) int array
        The faces kept in the solve (the fronts' among them).
    labels : (n,) int array
        Piece of every vertex, backs included (:func:`.cleanup.vertex_components`).
    count : int

    Returns
    -------
    (n,) bool array: points of a back piece whose every face, its corners taken to
    their twins, is a face of the front (either winding)
    """
    keys = cleanup.corner_keys(np.vstack([F_front, front[F_back]]), len(front))
    front_keys, back_keys = np.sort(keys[:len(F_front)]), keys[len(F_front):]
    # A sorted search: np.isin sorts both sides, twice the time on a large garment.
    found = np.minimum(np.searchsorted(front_keys, back_keys), max(len(front_keys) - 1, 0))
    on_front = front_keys[found] == back_keys if len(front_keys) else np.zeros(len(F_back), dtype=bool)
    copy_piece = np.bincount(labels[F_back[:, 0]], weights=~on_front, minlength=count) == 0
    return (front >= 0) & copy_piece[np.maximum(labels, 0)]


def interpolated_backs(V, F, labels, front, copied, W):
    """The front's weights where each point of a back that is not a copy lies on its front.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
        The faces solved on (the backs' left out).
    labels : (n,) int array
        Piece of every solved point; the backs' are -1.
    front, copied : (n,) arrays
        :func:`front_points` and :func:`copied_backs`.
    W : (n,J) csr matrix
        The fronts' weights.

    Returns
    -------
    points : (q,) int64 array
        Back points of backs that are not copies whose closest point lies on their own
        front (the others take their twins' weights, as a copy's points do).
    weights : (q,J) csr matrix
        The front's weights interpolated at those closest points.
    """
    points = np.flatnonzero((front >= 0) & ~copied)
    if points.size == 0:
        return points, sp.csr_matrix((0, W.shape[1]))
    piece = labels[front[points]]
    face_piece = labels[F[:, 0]]
    fronts = np.flatnonzero(np.isin(face_piece, np.unique(piece)))
    surface = BodySurface(V, F[fronts], W)
    _, face, closest = surface.closest_points(V[points])
    on_own_front = face_piece[fronts[face]] == piece
    weights = surface.interpolate(face[on_own_front], surface.barycentric(face[on_own_front], closest[on_own_front]))[0]
    return points[on_own_front], weights


__all__ = ["SHELL_COVER", "SHELL_GAP", "copied_backs", "interpolated_backs", "front_points"]
