"""Anchors for garment pieces that have no matched vertex.

The paper's solve is singular on such a piece (constants are in the null space
of Q), and the authors' code fails there. Each fallback picks a few *anchor*
vertices of the piece and the weights they are fixed to; the piece is then
inpainted from them like any other region, so it stays smooth.

* ``relax-angle``: vertices within D of the body, whatever their normals
  (a flared collar, a brim standing off the neck).
* ``nearest-part``: the piece's rim closest to an already weighted part of the
  same garment takes that part's weights (a button, a belt loop, an unwelded
  panel, a trouser leg over a body without legs).
* ``nearest-body``: the piece's rim closest to the body takes the body's weights
  there, however far (hair standing off the scalp).
* ``detached``: a piece farther than ``TOLERANCES.detached_gap`` × D from both
  takes, on every vertex, the body's weights at its closest approach: nothing
  lies beneath it, and rim anchors on separate limbs (trousers over a body
  without legs, between its hands) would stretch it across the gap.
* ``closest-point``: every vertex of the piece copies the body (last resort).

:func:`anchor_unmatched_pieces` applies them: pieces with matches (or relax-angle
anchors) are solved first, then every orphan is anchored in one wave to the nearer
of those weighted parts and the body, and solved.
"""

import numpy as np
import scipy.sparse as sp

from ..settings import TOLERANCES
from .nearest import nearest_shares

POLICY_MATCHED = "matched"
POLICY_RELAX_ANGLE = "relax-angle"
POLICY_NEAREST_PART = "nearest-part"
POLICY_NEAREST_BODY = "nearest-body"
POLICY_CLOSEST_POINT = "closest-point"
POLICY_DETACHED = "detached"


def relax_angle_anchors(piece, within_distance, masked):
    """Vertices of ``piece`` within D of the body, ignoring the normal test.

    Parameters
    ----------
    piece : (p,) int array
        Vertex ids of the piece.
    within_distance : (n,) bool array
    masked : (n,) bool array
        Vertices the artist forced to be inpainted; never anchors.

    Returns
    -------
    anchors : (a,) int array, possibly empty
    """
    return piece[within_distance[piece] & ~masked[piece]]


def nearest_body_anchors(piece, sq_dist, max_distance):
    """The rim of ``piece`` closest to the body: within D of its closest approach.

    Parameters
    ----------
    piece : (p,) int array
    sq_dist : (n,) float array
        Squared distance of every vertex to the body.
    max_distance : float
        D.

    Returns
    -------
    anchors : (a,) int array, non-empty
    gap : float
        Closest approach of the piece to the body.
    """
    dist = np.sqrt(sq_dist[piece])
    gap = float(dist.min())
    return piece[dist <= gap + max_distance], gap


def choose_fallback(policy, part_gap, body_gap, max_distance):
    """Pick the fallback for a piece that relax-angle could not anchor.

    Parameters
    ----------
    policy : str
        Settings' ``island_policy``.
    part_gap, body_gap : float
        Closest approach to the weighted garment and to the body.
    max_distance : float
        D.

    Returns
    -------
    name : str
        One of the ``POLICY_*`` names.
    """
    if policy == "closest-point":
        return POLICY_CLOSEST_POINT
    if policy == "relax":
        return POLICY_NEAREST_BODY
    if policy == "nearest-part":
        return POLICY_NEAREST_PART if np.isfinite(part_gap) else POLICY_NEAREST_BODY
    # auto: attach to whichever is closer, the rest of the garment or the body.
    if part_gap <= body_gap:
        return POLICY_NEAREST_PART
    return POLICY_DETACHED if body_gap > TOLERANCES.detached_gap * max_distance else POLICY_NEAREST_BODY


def anchor_unmatched_pieces(state):
    """Give every piece with no matched vertex anchors, then solve everything.

    Parameters
    ----------
    state : solve.Solve
        The garment's solve: ``labels`` (n,) piece ids, ``known`` (n,) bool, ``mask``
        (n,) bool, ``m`` (the match dict), ``V`` (n,3), ``D``, ``W`` (n,J) csr,
        ``settings``, and the methods ``pieces()``, ``anchor(...)`` and ``solve(...)``.
    """
    policy = state.settings.island_policy
    pieces = state.pieces()
    orphan = []
    for c, piece in enumerate(pieces):
        if state.known[piece].any():
            state.reports[c] = (POLICY_MATCHED, 0.0)
        elif policy == "closest-point":
            state.anchor(piece, state.m["weights"][piece], POLICY_CLOSEST_POINT, c)
        else:
            anchors = relax_angle_anchors(piece, state.m["within_distance"], state.mask)
            if anchors.size:
                state.anchor(anchors, state.m["weights"][anchors], POLICY_RELAX_ANGLE, c)
            else:
                orphan.append(c)
    orphans = set(orphan)
    state.solve([c for c in range(len(pieces)) if c not in orphans])
    if orphan:
        _anchor_orphans(state, policy, pieces, orphan)
        state.solve(orphan)


def _closest_copy(piece, m, count):
    """(count,J) csr: ``count`` copies of the weights of the piece's points nearest the body, ties shared."""
    sq = m["sq_dist"][piece]
    tied = piece[sq <= sq.min() * (1.0 + TOLERANCES.tie) ** 2 + np.finfo(float).tiny]
    mean = sp.csr_matrix(m["weights"][tied].mean(axis=0))
    return mean[np.zeros(count, dtype=np.int64)]


def _anchor_orphans(state, policy, pieces, orphan):
    """Anchor every orphan piece to the nearer of the weighted garment and the body, in one wave.

    One k-d tree over the weighted vertices serves all orphans, so thousands of loose
    pieces (hair cards) cost one query, not one tree each.
    """
    weighted = np.flatnonzero(state.known & (state.labels >= 0))
    members = np.concatenate([pieces[c] for c in orphan])
    if weighted.size:
        dist, shares = nearest_shares(state.V[weighted], state.V[members])
        copied = (shares @ state.W[weighted]).tocsr()
    else:
        dist, copied = np.full(members.size, np.inf), None
    # Rows are gathered per source and cut out once: a slice per piece is a sparse
    # index each, which for 50k hair cards costs more than the rest of the transfer.
    from_part, from_body = ([], []), ([], [])
    at = 0
    for c in orphan:
        piece = pieces[c]
        d, own = dist[at:at + piece.size], np.arange(at, at + piece.size)
        at += piece.size
        part_gap = float(d.min())
        body_anchors, body_gap = nearest_body_anchors(piece, state.m["sq_dist"], state.D)
        name = choose_fallback(policy, part_gap, body_gap, state.D)
        state.reports[c] = (name, part_gap if name == POLICY_NEAREST_PART else body_gap)
        if name == POLICY_DETACHED:
            state.fix(piece, _closest_copy(piece, state.m, piece.size))
        elif name == POLICY_NEAREST_PART:
            near = d <= part_gap + state.D
            from_part[0].append(piece[near])
            from_part[1].append(own[near])
        else:
            anchors = piece if name == POLICY_CLOSEST_POINT else body_anchors
            from_body[0].append(anchors)
            from_body[1].append(anchors)
    for (points, rows), source in ((from_part, copied), (from_body, state.m["weights"])):
        if points:
            state.fix(np.concatenate(points), source[np.concatenate(rows)])
