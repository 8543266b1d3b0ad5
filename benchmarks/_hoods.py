"""A hood for every case, cut from its own body: a probe for a garment the shared cases lack.

The hidden characters wear hoods, and no shared case does. :func:`hooded` replaces a
case's garments with one hood: the body's surface around the head and down to the
top of the shoulders, open at the face, moved off the body along its normals. It
hugs the neck and shoulders at its rim (0.2 D) and stands ``looseness`` × D off the
crown, linear in the height between, as a hood worn up drapes. It has no authors'
weights, so only the baselines bound it.
"""

import dataclasses

import numpy as np

from _cases import Mesh
from usd_skin_transfer.core import cleanup
from usd_skin_transfer.core.matching import vertex_normals
from usd_skin_transfer.quality.body_axes import body_frame
from usd_skin_transfer.quality.metrics import matching_distance
from usd_skin_transfer.quality.skeleton_roles import find_roles

#: The hood's extent, as fractions of the body's height: down from the head joint, and
#: across (from the axis through it); the face is left open above the chin.
REACH_DOWN, RADIUS, CHIN = 0.08, 0.12, 0.02
#: How far the hood stands off at its rim, × D.
RIM_OFFSET = 0.2
#: A body point faces forward (is the face, left open) past this cosine with the front axis.
FACE_COSINE = 0.3


def _head_frame(case):
    """The head joint's rest position and the body's up and front axes ((3,) arrays each), or None."""
    sk = case.skeleton
    roles = find_roles(sk.joints, sk.parents)
    frame = body_frame(sk.bind[:, 3, :3], roles, sk.up_axis) if "head" in roles else None
    if frame is None:
        return None
    return sk.bind[roles["head"], 3, :3], np.asarray(frame.up), np.asarray(frame.front)


def hood_faces(case):
    """The body's faces a hood covers: (k,3) int array into the body's points, or None (no head, no frame).

    The largest connected piece of the faces within :data:`RADIUS` of the head's vertical
    axis, above :data:`REACH_DOWN` below the head joint, without the face.
    """
    region = _hood_region(case)
    return None if region is None else region[0]


def _hood_region(case):
    """:func:`hood_faces`, with the body's up axis ((3,) array) and vertex normals ((n,3) array); or None."""
    head = _head_frame(case)
    if head is None:
        return None
    position, up, front = head
    body = case.body
    normals = vertex_normals(body.points, body.faces)
    height = np.ptp(body.points @ up)
    relative = body.points - position
    above = relative @ up
    across = np.linalg.norm(relative - np.outer(above, up), axis=1)
    face = (normals @ front > FACE_COSINE) & (above > -CHIN * height)
    inside = (above > -REACH_DOWN * height) & (across < RADIUS * height) & ~face
    F = body.faces[inside[body.faces].all(axis=1)]
    if len(F) == 0:
        return None
    return F[_largest_piece(F, len(body.points))], up, normals


def _largest_piece(F, n):
    """(m,) bool: the faces of ``F`` in its largest vertex-connected piece."""
    piece = cleanup.vertex_components(F, n)[0][F[:, 0]]
    return piece == np.bincount(piece).argmax()


def hood(case, looseness):
    """The case's hood, ``looseness`` × D off the crown; a :class:`_cases.Mesh`, or None."""
    region = _hood_region(case)
    if region is None:
        return None
    F, up, normals = region
    used, F = np.unique(F, return_inverse=True)
    P = case.body.points[used]
    height = P @ up
    t = (height - height.min()) / max(np.ptp(height), np.finfo(float).tiny)
    D = matching_distance(P)
    offset = D * (RIM_OFFSET + (looseness - RIM_OFFSET) * t)
    path = case.body.path.rsplit("/", 1)[0] + "/Hood"
    return Mesh(path, P + normals[used] * offset[:, None], F.reshape(-1, 3).astype(np.int64))


def hooded(case, looseness):
    """The case with its garments replaced by its hood (none where it has no head), no authors' weights."""
    if looseness <= 0:
        return case
    h = hood(case, looseness)
    return dataclasses.replace(case, garments=[] if h is None else [h], truth={})
