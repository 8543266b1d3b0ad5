"""How a garment is wound: one side of a double-sided shell, and pieces wound inwards.

A double-sided shell (every face twice, once each way, as real-time assets
model cloth seen from both sides) cancels its own vertex normals, so no point
of it could match: one face of each coincident pair is kept, then wound like
any other piece.

A piece whose points near the body mostly face away from it (their normals
oppose the body's) was wound inwards, and is turned. Two kinds of point do not
count as that evidence:

* a point with the garment's own outer layer behind it (see
  :func:`.layers.outer_layer_behind`) is the inner layer of a piece with
  thickness: on a piece wound outwards it faces the body. A loose double-layered
  top's inner layer lies nearer the body than its outer one and outvoted it. The
  test is made both ways, so a piece with thickness exported inside out (its inner
  layer facing away, with the layer behind it the other way) does not vote with it;
* a closed piece says where its outside is by its enclosed volume, whatever
  lies near it (a knee pad wrapped round the knee faces the body from its inner side).

A doubtful piece is voted on patch by patch where it has several: patches joined
at a point or along an edge of three faces were each wound on their own.
"""

import igl
import numpy as np

from ..settings import TOLERANCES
from . import cleanup, layers, orientation
from .matching import normal_cosines, vertex_normals


def one_sided_faces(V, F):
    """The faces to solve on, consistently wound, and their vertex normals.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array, welded

    Returns
    -------
    F_kept : (k,3) int64 array
        ``F`` without the later of coincident faces (the same three corners, either winding).
    F_oriented : (k,3) int64 array
        ``F_kept`` wound consistently within each patch (:func:`.orientation.oriented_faces`).
    N : (n,3) float array
        Unit vertex normals of ``F_oriented``, zero where undefined.
    """
    oriented = orientation.oriented_faces(F)
    N = vertex_normals(V, oriented)
    # Only cancelled normals (or points in no face) make the search for coincident faces worth it.
    if len(F) and not N.any(axis=1).all():
        distinct = cleanup.distinct_faces(F)
        if len(distinct) < len(F):
            F, oriented = distinct, orientation.oriented_faces(distinct)
            N = vertex_normals(V, oriented)
    return F, oriented, N


def inward_faces(V, F, N, labels, count, m, body, max_distance):
    """Which faces to turn, and how many pieces or patches that is.

    A piece is voted on as a whole. A doubtful one (:func:`inward_pieces`) made of
    several patches, joined at a point or along an edge of three faces or more, is
    voted on patch by patch: a winding is made consistent only across edges that two
    faces share, so each patch was wound on its own (a buckle modelled inside out
    and welded to its strap at one corner).

    Parameters
    ----------
    V, F, N, labels, count, m, body, max_distance
        As for :func:`inward_pieces`, ``labels`` and ``count`` the vertex-connected pieces.

    Returns
    -------
    turn : (m,) bool array
        Faces to reverse.
    turned : int
        Pieces and patches turned.
    """
    units, face_units, n_units = labels, labels[F[:, 0]], count
    votes = _votes(labels, count, m, max_distance)
    suspect = votes[1][np.maximum(face_units, 0)] & (face_units >= 0)
    if suspect.any():
        patches = igl.orientable_patches(F[suspect])
        if patches.max() + 1 > np.unique(face_units[suspect]).size:
            face_units = face_units.copy()
            face_units[suspect] = count + patches
            units = labels.copy()
            units[F[suspect].ravel()] = np.repeat(face_units[suspect], 3)  # a joining point takes one of its patches
            n_units = count + int(patches.max()) + 1
            votes = _votes(units, n_units, m, max_distance)
    turn = inward_pieces(V, F, N, units, n_units, m, body, max_distance, face_units, votes)
    return turn[face_units], int(turn.sum())


def _votes(labels, count, m, max_distance):
    """Each piece's vote for its winding ((count,) float, > 0 outwards) and whether it is doubtful ((count,) bool).

    Doubtful: a piece that votes inwards, or outwards by less than its points facing
    away from the body vote against it, or whose points just beyond D mostly face the
    body. The last two may be a piece with thickness wound inside out: its inner layer
    faces away from the body and votes for it, while its outer layer faces the body
    (near it, as on a knee pad, or beyond D, as on a lined top).
    """
    near = m["within_distance"] & (labels >= 0)
    cos = m["cos"]
    facing = np.bincount(labels[near], weights=np.maximum(cos[near], 0.0), minlength=count)
    away = np.bincount(labels[near], weights=np.maximum(-cos[near], 0.0), minlength=count)
    beyond = ~m["within_distance"] & (m["sq_dist"] <= (layers.LAYER_REACH * max_distance) ** 2) & (labels >= 0)
    beyond_vote = np.bincount(labels[beyond], weights=cos[beyond], minlength=count)
    return _tied_to_zero(facing - away, facing + away), (facing < 2.0 * away) | (beyond_vote < 0)


def _tied_to_zero(vote, magnitude):
    """``vote`` ((count,) float), 0 where it is within rounding of a tie among votes summing to ``magnitude``.

    Points facing the body and away from it by the same cosines cancel; what is
    left is rounding's, and a rotation would round it the other way.
    """
    return np.where(np.abs(vote) <= TOLERANCES.tie * magnitude, 0.0, vote)


def inward_pieces(V, F, N, labels, count, m, body, max_distance, face_labels, votes):
    """Which pieces (or patches: whatever ``labels`` numbers) to turn.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array, consistently wound within each piece
    N : (n,3) float array
        Unit vertex normals, oriented like ``F``.
    labels : (n,) int array
        Piece of every vertex, -1 for a point in no face.
    count : int
        Number of pieces.
    m : dict
        The match of :func:`.matching.match` (``cos``, ``within_distance``).
    body : BodySurface
    max_distance : float
        D.
    face_labels : (m,) int array
        Piece of every face.
    votes : tuple
        :func:`_votes` of ``labels``: each piece's vote and whether it is doubtful.

    Returns
    -------
    (count,) bool array
    """
    vote, doubtful = votes
    if not doubtful.any():  # the usual garment: no rays cast, no volume measured
        return vote < 0
    vote = vote.copy()  # the layered points' votes are taken off below, not off the caller's
    near = m["within_distance"] & (labels >= 0)
    cos = m["cos"]
    near_doubtful = near & doubtful[np.maximum(labels, 0)]
    # Inner layers do not vote, as the piece is wound (they face the body) or as it
    # would be turned (they face away): the same points either way, so a piece and its
    # inside-out twin get opposite votes.
    for points, faces, normals in ((np.flatnonzero(near_doubtful & (cos < 0)), F, N),
                                   (np.flatnonzero(near_doubtful & (cos > 0)), F[:, ::-1], -N)):
        if points.size:
            layered = points[layers.layered_points(V, faces, normals, points, body, max_distance)[0]]
            vote -= np.bincount(labels[layered], weights=cos[layered], minlength=count)
    turn = _tied_to_zero(vote, np.bincount(labels[near], weights=np.abs(cos[near]), minlength=count)) < 0
    candidates = np.flatnonzero(turn)
    if candidates.size:
        turn[candidates] = ~(enclosed_volumes(V, F, face_labels, candidates) > 0)
    return turn


def turned_faces(V, F, N, cos, turn, body):
    """``F`` with the faces ``turn`` reversed, and the vertex normals and cosines to match.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array
    N : (n,3) float array
        Unit vertex normals of ``F``.
    cos : (n,) float array
        Cosines between ``N`` and the body's normal at each point's closest point.
    turn : (m,) bool array
    body : BodySurface

    Returns
    -------
    F_turned : (m,3) int64 array
    N_turned : (n,3) float array
    cos_turned : (n,) float array
    """
    F_turned = np.where(turn[:, None], F[:, ::-1], F)
    corners = np.bincount(F.ravel(), minlength=len(V))
    reversed_corners = np.bincount(F[turn].ravel(), minlength=len(V))
    whole = (reversed_corners == corners) & (corners > 0)
    sign = np.where(whole, -1.0, 1.0)
    N_turned, cos_turned = N * sign[:, None], cos * sign
    joining = np.flatnonzero((reversed_corners > 0) & ~whole)  # a point of a turned patch and of one that stays
    if joining.size:
        N_turned[joining] = vertex_normals(V, F_turned)[joining]
        _, face, point = body.closest_points(V[joining])
        body_normals = body.interpolate(face, body.barycentric(face, point))[1]
        cos_turned[joining] = normal_cosines(N_turned[joining], body_normals)
    return F_turned, N_turned, cos_turned


def enclosed_volumes(V, F, face_labels, pieces):
    """Signed volume each piece encloses, where it is closed.

    A closed piece (every edge shared by exactly two of its faces, which run along
    it in opposite directions) has an inside and an outside whatever lies near it:
    positive when its faces wind outwards.

    Parameters
    ----------
    V : (n,3) float array
    F : (m,3) int array, consistently wound within each piece
    face_labels : (m,) int array
        Piece of every face (a piece of :func:`.cleanup.vertex_components`, or a patch of one).
    pieces : (p,) int array
        The pieces to measure.

    Returns
    -------
    volumes : (p,) float64 array, NaN for a piece with an open or non-manifold edge
    """
    rank = np.full(int(face_labels.max(initial=-1)) + 1, -1)
    rank[pieces] = np.arange(len(pieces))
    keep = rank[np.maximum(face_labels, 0)] >= 0
    F, piece = F[keep], rank[face_labels[keep]]
    tail, head = F.ravel(), np.roll(F, -1, axis=1).ravel()
    # Undirected edge key, then its direction in the lowest bit: a closed piece uses
    # every edge twice, once each way.
    keys = (np.minimum(tail, head) * len(V) + np.maximum(tail, head)) * 2 + (tail < head)
    order = np.argsort(keys, kind="stable")
    keys = keys[order]
    edge = keys >> 1
    starts = np.flatnonzero(np.concatenate([[True], edge[1:] != edge[:-1], [True]]))
    first = starts[:-1]
    twice_each_way = (np.diff(starts) == 2) & (keys[first] != keys[np.minimum(first + 1, len(keys) - 1)])
    # Every face on an edge that is not: a third face's patch is open there too.
    on_open_edge = np.repeat(~twice_each_way, np.diff(starts))
    open_piece = np.zeros(len(pieces), dtype=bool)
    open_piece[np.repeat(piece, 3)[order[on_open_edge]]] = True
    if open_piece.all():  # the usual candidate: an open garment wound inwards
        return np.full(len(pieces), np.nan)
    # About each piece's own centre (of its faces' first corners), so a piece far
    # from the origin keeps its digits.
    sizes = np.maximum(np.bincount(piece, minlength=len(pieces)), 1)
    corner = V[F[:, 0]]
    centre = np.stack([np.bincount(piece, weights=corner[:, d], minlength=len(pieces)) for d in range(3)], 1)
    centre = (centre / sizes[:, None])[piece]
    a, b, c = corner - centre, V[F[:, 1]] - centre, V[F[:, 2]] - centre
    volumes = np.bincount(piece, weights=np.einsum("ij,ij->i", a, np.cross(b, c)), minlength=len(pieces)) / 6.0
    return np.where(open_piece, np.nan, volumes)
