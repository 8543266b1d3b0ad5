"""Generate the procedural sample character under ``sample_stages/character/``.

The character is a 1.75 m humanoid in A-pose (+Y up, metres, facing +Z, its
left side on +X) with a Mixamo-style 22-joint UsdSkel Skeleton, a skinned body
made of overlapping closed tubes, five unbound garments of increasing
difficulty spread over the layer types a pipeline meets (root layer, sublayer,
reference, ``.usdc`` payload, transformed reference) and two distractors that a
skin-transfer tool must leave alone (a floor outside the SkelRoot and a rigidly
bound hat). See ``sample_stages/README.md`` for the inventory.

The output is deterministic: no randomness, and every coordinate and weight is
rounded before it is written so that the committed files can be compared
byte for byte with a fresh run (``tests/test_sample_stages.py`` does).

Usage::

    python sample_stages/make_sample_stages.py [--output DIR]
"""

import argparse
import dataclasses
from pathlib import Path

import igl
import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt
from scipy.interpolate import PchipInterpolator

#: Default output folder, next to this script.
DEFAULT_OUTPUT = Path(__file__).resolve().parent / "character"

#: Decimals kept for coordinates (micrometres) and weights; see module docstring.
POINT_DECIMALS = 6
WEIGHT_DECIMALS = 6

#: Influences per vertex on the body.
MAX_INFLUENCES = 4

#: Unit direction of both upper arms' chain in A-pose (45 degrees below horizontal).
ARM_DIR = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0])

# --------------------------------------------------------------------------------------
# Skeleton
# --------------------------------------------------------------------------------------

#: Left and central joints: leaf name -> (parent leaf name, skeleton-space position).
#: Right joints are mirrored from the left ones in :func:`joint_table`.
_LEFT_AND_CENTRE = {
    "Hips": (None, (0.0, 0.95, 0.0)),
    "Spine": ("Hips", (0.0, 1.05, 0.0)),
    "Spine1": ("Spine", (0.0, 1.17, 0.0)),
    "Spine2": ("Spine1", (0.0, 1.30, 0.0)),
    "Neck": ("Spine2", (0.0, 1.50, 0.0)),
    "Head": ("Neck", (0.0, 1.60, 0.0)),
    "LeftShoulder": ("Spine2", (0.03, 1.42, 0.0)),
    "LeftArm": ("LeftShoulder", (0.17, 1.40, 0.0)),
    "LeftForeArm": ("LeftArm", tuple(np.array([0.17, 1.40, 0.0]) + 0.28 * ARM_DIR)),
    "LeftHand": ("LeftForeArm", tuple(np.array([0.17, 1.40, 0.0]) + 0.53 * ARM_DIR)),
    "LeftUpLeg": ("Hips", (0.10, 0.92, 0.0)),
    "LeftLeg": ("LeftUpLeg", (0.10, 0.50, 0.0)),
    "LeftFoot": ("LeftLeg", (0.10, 0.08, 0.0)),
    "LeftToeBase": ("LeftFoot", (0.10, 0.03, 0.12)),
}

#: End sites of leaf joints (where their bone segment ends), left side only.
_END_SITES = {
    "Head": (0.0, 1.75, 0.0),
    "LeftHand": tuple(np.array([0.17, 1.40, 0.0]) + 0.70 * ARM_DIR),
    "LeftToeBase": (0.10, 0.03, 0.20),
}

#: Skeleton order: parents before children, left chains before right chains.
_ORDER = (
    "Hips", "Spine", "Spine1", "Spine2", "Neck", "Head",
    "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
    "RightShoulder", "RightArm", "RightForeArm", "RightHand",
    "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
    "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase",
)


def _mirror_name(name):
    """Map a left joint name to the right one (centre joints map to themselves)."""
    return name.replace("Left", "Right") if name and name.startswith("Left") else name


def _mirror_point(p):
    """Mirror a point through the character's sagittal plane (x = 0)."""
    return (-p[0], p[1], p[2])


@dataclasses.dataclass(frozen=True)
class Skeleton:
    """Joint names, UsdSkel joint paths, positions and bone segments.

    ``heads[j]`` and ``tails[j]`` are the skeleton-space ends of joint ``j``'s
    bone segment (to its main child or its end site), used by the weights.
    """

    names: tuple
    paths: tuple
    heads: np.ndarray
    tails: np.ndarray

    def index(self, name):
        """Skeleton index of the joint with leaf name ``name``."""
        return self.names.index(name)


def joint_table():
    """Build the full (mirrored) :class:`Skeleton` in :data:`_ORDER`."""
    table, ends = dict(_LEFT_AND_CENTRE), dict(_END_SITES)
    for name, (parent, pos) in _LEFT_AND_CENTRE.items():
        if name.startswith("Left"):
            table[_mirror_name(name)] = (_mirror_name(parent), _mirror_point(pos))
    for name, pos in _END_SITES.items():
        ends[_mirror_name(name)] = _mirror_point(pos)

    def path(name):
        """UsdSkel joint path: ancestors' names joined by '/'."""
        parent = table[name][0]
        return name if parent is None else f"{path(parent)}/{name}"

    # A joint's bone runs to its first child in skeleton order (Spine2 -> Neck).
    first_child = {}
    for name in _ORDER:
        first_child.setdefault(table[name][0], name)
    heads = np.array([table[n][1] for n in _ORDER], dtype=np.float64)
    tails = np.array([table[first_child[n]][1] if n in first_child else ends[n]
                      for n in _ORDER], dtype=np.float64)
    return Skeleton(_ORDER, tuple(path(n) for n in _ORDER), heads, tails)


def _bone_frame(direction):
    """Rotation rows (X, Y, Z) with Y along the bone, Mixamo-style.

    Z follows the character's forward axis (+Z) where possible, which keeps the
    bend axis of elbows and knees on local X.
    """
    y = direction / np.linalg.norm(direction)
    hint = np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.7 else np.array([0.0, -1.0, 0.0])
    z = hint - hint.dot(y) * y
    z /= np.linalg.norm(z)
    return np.array([np.cross(y, z), y, z])


def bind_transforms(skeleton):
    """Skeleton-space bind matrices (Gf row-vector layout) of every joint."""
    mats = []
    for head, tail in zip(skeleton.heads, skeleton.tails):
        m = np.identity(4)
        m[:3, :3] = _bone_frame(tail - head)
        m[3, :3] = head
        mats.append(m)
    return _matrix_array(mats)


#: Decimals kept in joint matrices: far below float32 skinning precision, and
#: it hides last-bit differences of matrix inverses between platforms.
MATRIX_DECIMALS = 12


def _matrix_array(matrices):
    """Vt.Matrix4dArray of rounded matrices without negative zeros."""
    rounded = np.round(np.asarray(matrices, dtype=np.float64), MATRIX_DECIMALS) + 0.0
    return Vt.Matrix4dArray([Gf.Matrix4d(*m.ravel().tolist()) for m in rounded])


# --------------------------------------------------------------------------------------
# Mesh primitives (numpy only)
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Mesh:
    """A polygon mesh as USD stores it: points, faceVertexCounts, faceVertexIndices."""

    points: np.ndarray
    counts: np.ndarray
    indices: np.ndarray


def _ring_faces(n_rings, n_around, offset=0):
    """Quads joining consecutive rings of a tube, wound outward (see :func:`tube`)."""
    k, i = np.meshgrid(np.arange(n_rings - 1), np.arange(n_around), indexing="ij")
    a = k * n_around + i
    b = k * n_around + (i + 1) % n_around
    quads = np.stack([a, b, b + n_around, a + n_around], axis=-1).reshape(-1, 4)
    return quads + offset


def tube(centers, radii_a, radii_b, axis_t, axis_x, n_around, poles=(None, None)):
    """Sweep elliptic rings along ``centers`` into a quad tube, optionally capped.

    Ring ``k`` is ``c_k + a_k cos(t) X + b_k sin(t) Y`` with ``Y = T x X``. Rings
    must progress with the solid on the inside (e.g. along +T for a plain tube);
    quads are then wound so their right-hand normal points outward. ``poles``
    are optional cap apex points for the first and last ring (triangle fans).
    """
    centers = np.atleast_2d(np.asarray(centers, dtype=np.float64))
    n_rings = len(centers)
    t = np.broadcast_to(np.asarray(axis_t, dtype=np.float64), (n_rings, 3))
    x = np.broadcast_to(np.asarray(axis_x, dtype=np.float64), (n_rings, 3))
    x = x - np.sum(x * t, axis=1, keepdims=True) * t / np.sum(t * t, axis=1, keepdims=True)
    x = x / np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(t, x)
    y = y / np.linalg.norm(y, axis=1, keepdims=True)
    theta = 2.0 * np.pi * np.arange(n_around) / n_around
    ca = np.asarray(radii_a, dtype=np.float64)[:, None, None] * np.cos(theta)[None, :, None]
    sb = np.asarray(radii_b, dtype=np.float64)[:, None, None] * np.sin(theta)[None, :, None]
    rings = centers[:, None, :] + ca * x[:, None, :] + sb * y[:, None, :]
    points = [rings.reshape(-1, 3)]
    faces = [list(q) for q in _ring_faces(n_rings, n_around)]
    for which, pole in enumerate(poles):
        if pole is None:
            continue
        apex = sum(len(p) for p in points)
        points.append(np.asarray(pole, dtype=np.float64)[None, :])
        ring = np.arange(n_around) + (0 if which == 0 else (n_rings - 1) * n_around)
        nxt = np.roll(ring, -1)
        # Start cap faces -T, end cap faces +T (counter-clockwise seen from outside).
        pairs = zip(nxt, ring) if which == 0 else zip(ring, nxt)
        faces.extend([apex, int(u), int(v)] for u, v in pairs)
    return _mesh_from_faces(np.concatenate(points), faces)


def _mesh_from_faces(points, faces):
    """Build a :class:`Mesh` from a list of vertex-index lists."""
    counts = np.array([len(f) for f in faces], dtype=np.int64)
    indices = np.concatenate([np.asarray(f, dtype=np.int64) for f in faces])
    return Mesh(np.asarray(points, dtype=np.float64), counts, indices)


def concatenate(meshes):
    """Join meshes into one (vertex indices offset, no welding)."""
    offsets = np.cumsum([0] + [len(m.points) for m in meshes[:-1]])
    return Mesh(np.concatenate([m.points for m in meshes]),
                np.concatenate([m.counts for m in meshes]),
                np.concatenate([m.indices + o for m, o in zip(meshes, offsets)]))


def mirrored(mesh):
    """Mirror through x = 0 and reverse every face so the winding stays outward."""
    points = mesh.points * np.array([-1.0, 1.0, 1.0])
    starts = np.concatenate([[0], np.cumsum(mesh.counts)[:-1]])
    faces = [mesh.indices[s:s + c][::-1] for s, c in zip(starts, mesh.counts)]
    return _mesh_from_faces(points + 0.0, faces)  # + 0.0 turns -0.0 into 0.0


def welded(mesh, decimals=9):
    """Merge coincident vertices, keeping first occurrences in their original order."""
    keys = np.round(mesh.points, decimals) + 0.0
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return Mesh(mesh.points[first[order]], mesh.counts, rank[inverse.ravel()][mesh.indices])


def without_faces(mesh, drop):
    """Remove the faces flagged in ``drop`` and the vertices no face uses any more."""
    starts = np.concatenate([[0], np.cumsum(mesh.counts)[:-1]])
    faces = [mesh.indices[s:s + c] for s, c, d in zip(starts, mesh.counts, drop) if not d]
    used = np.unique(np.concatenate(faces))
    remap = np.full(len(mesh.points), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return _mesh_from_faces(mesh.points[used], [remap[f] for f in faces])


def triangles(mesh):
    """Fan-triangulate every face, shape (m, 3) int64."""
    starts = np.concatenate([[0], np.cumsum(mesh.counts)[:-1]])
    tris = []
    for count in np.unique(mesh.counts):
        # Faces of one size at a time, so the fan is a vectorised gather.
        corners = mesh.indices[starts[mesh.counts == count][:, None] + np.arange(count)]
        for i in range(1, count - 1):
            tris.append(corners[:, [0, i, i + 1]])
    return np.concatenate(tris).astype(np.int64)


def face_centroids(mesh):
    """Mean of each face's corners, shape (faces, 3)."""
    face_ids = np.repeat(np.arange(len(mesh.counts)), mesh.counts)
    sums = np.zeros((len(mesh.counts), 3))
    np.add.at(sums, face_ids, mesh.points[mesh.indices])
    return sums / mesh.counts[:, None]


def vertex_normals(mesh):
    """Area-weighted unit vertex normals from the fan triangulation."""
    tris = triangles(mesh)
    p = mesh.points
    n = np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]])
    acc = np.zeros_like(p)
    for corner in range(3):
        np.add.at(acc, tris[:, corner], n)
    return acc / np.linalg.norm(acc, axis=1, keepdims=True)


def offset(mesh, distance):
    """Move every vertex along its normal by ``distance`` (scalar or per vertex)."""
    d = np.broadcast_to(np.asarray(distance, dtype=np.float64), (len(mesh.points),))
    return dataclasses.replace(mesh, points=mesh.points + d[:, None] * vertex_normals(mesh))


#: Passes of :func:`pushed_outside`; the sample garments settle in two or three.
_PUSH_ITERATIONS = 6


def pushed_outside(mesh, body, clearance):
    """Move vertices that are inside ``body`` or closer than ``clearance`` outward.

    Such a vertex goes to its closest body point plus ``clearance`` along the
    direction away from the body. The body is a union of overlapping closed
    parts, so the winding-number sign is the one that stays correct.
    """
    v, f = body.points, triangles(body)
    points = mesh.points.copy()
    todo = np.arange(len(points))
    # A vertex deep inside can be closest to a part's buried surface (the arm
    # tube inside the torso), so one push may land inside another part: repeat
    # on the vertices that moved until none is too close.
    for _ in range(_PUSH_ITERATIONS):
        sd, _, closest, _ = igl.signed_distance(
            points[todo], v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER)
        bad = sd < clearance * 0.999
        if not bad.any():
            break
        todo, sd, closest = todo[bad], sd[bad], closest[bad]
        away = (points[todo] - closest) * np.where(sd < 0, -1.0, 1.0)[:, None]
        length = np.linalg.norm(away, axis=1, keepdims=True)
        away = np.divide(away, length, out=np.zeros_like(away), where=length > 1e-12)
        points[todo] = closest + clearance * away
    return dataclasses.replace(mesh, points=points)


def _smooth(keys, values):
    """Shape-preserving cubic through (keys, values); used for radius profiles."""
    return PchipInterpolator(np.asarray(keys, float), np.asarray(values, float))


def _arclength_params(curve_points, n):
    """``n`` curve parameters in [0, 1] evenly spaced in arclength along ``curve_points``."""
    seg = np.linalg.norm(np.diff(curve_points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    return np.interp(np.linspace(0.0, s[-1], n), s, np.linspace(0.0, 1.0, len(s)))


# --------------------------------------------------------------------------------------
# Body parts
# --------------------------------------------------------------------------------------

#: Torso cross-section keys: height y, half width a (x), half depth b (z).
_TORSO_KEYS = np.array([
    (0.835, 0.050, 0.040), (0.850, 0.100, 0.075), (0.890, 0.150, 0.100),
    (0.970, 0.170, 0.110), (1.050, 0.152, 0.100), (1.120, 0.138, 0.095),
    (1.220, 0.150, 0.105), (1.300, 0.160, 0.110), (1.380, 0.176, 0.100),
    (1.420, 0.180, 0.085), (1.455, 0.130, 0.065), (1.475, 0.075, 0.055),
    (1.485, 0.050, 0.045),
])
_TORSO_A = _smooth(_TORSO_KEYS[:, 0], _TORSO_KEYS[:, 1])
_TORSO_B = _smooth(_TORSO_KEYS[:, 0], _TORSO_KEYS[:, 2])

#: Arm radii against arclength from the arm tube's start (0.05 m inside LeftArm).
_ARM_KEYS = np.array([
    (0.00, 0.048, 0.048), (0.05, 0.050, 0.050), (0.20, 0.045, 0.044),
    (0.33, 0.038, 0.037), (0.45, 0.040, 0.036), (0.58, 0.028, 0.024),
    (0.64, 0.045, 0.015), (0.70, 0.040, 0.013), (0.75, 0.015, 0.008),
])
_ARM_START = np.array([0.17, 1.40, 0.0]) - 0.05 * ARM_DIR

#: Leg radius against height (left leg axis at x = 0.10).
_LEG_KEYS = np.array([
    (0.97, 0.070), (0.88, 0.080), (0.75, 0.069), (0.60, 0.055), (0.52, 0.048),
    (0.42, 0.053), (0.25, 0.040), (0.12, 0.034), (0.07, 0.034),
])
_LEG_X = 0.10

#: Foot keys against z: centre height y, half width a (x), half height b (y).
_FOOT_KEYS = np.array([
    (-0.065, 0.055, 0.030, 0.030), (-0.040, 0.055, 0.036, 0.035),
    (0.050, 0.045, 0.042, 0.032), (0.130, 0.035, 0.045, 0.022),
    (0.195, 0.032, 0.035, 0.015),
])


def torso_shell(y0, y1, n_rings, n_around, caps=False):
    """Tube on the torso's elliptic profile between heights y0 and y1.

    Rings are spaced evenly in arclength of the profile, so the rounded hips,
    crotch and shoulders get as many rings as the straight waist. The body uses
    it capped; the tops and trousers use it open and offset.
    """
    dense_y = np.linspace(y0, y1, 2000)
    curve = np.stack([_TORSO_A(dense_y), dense_y, _TORSO_B(dense_y)], axis=1)
    ys = y0 + (y1 - y0) * _arclength_params(curve, n_rings)
    centers = np.stack([np.zeros_like(ys), ys, np.zeros_like(ys)], axis=1)
    poles = ((0.0, y0 - 0.005, 0.0), (0.0, y1 + 0.005, 0.0)) if caps else (None, None)
    return tube(centers, _TORSO_A(ys), _TORSO_B(ys), (0, 1, 0), (1, 0, 0), n_around, poles)


def _revolved(ys, radii_x, radii_z, n_around, poles):
    """Vertical tube around the y axis (neck, head, hat), rings bottom to top."""
    ys = np.asarray(ys, dtype=np.float64)
    centers = np.stack([np.zeros_like(ys), ys, np.zeros_like(ys)], axis=1)
    return tube(centers, radii_x, radii_z, (0, 1, 0), (1, 0, 0), n_around, poles)


def neck_part():
    """Neck cylinder from inside the torso into the head."""
    ys = np.linspace(1.44, 1.62, 12)
    r = np.interp(ys, [1.44, 1.62], [0.055, 0.049])
    return _revolved(ys, r, r, 24, ((0, 1.435, 0), (0, 1.625, 0)))


def head_part():
    """Ellipsoidal head, 1.755 m at the crown."""
    centre, radii = np.array([0.0, 1.655, 0.01]), np.array([0.085, 0.100, 0.100])
    phi = np.linspace(0.0, np.pi, 24)[1:-1]
    ys = centre[1] - radii[1] * np.cos(phi)
    mesh = _revolved(ys, radii[0] * np.sin(phi), radii[2] * np.sin(phi), 32,
                     ((0, centre[1] - radii[1], 0), (0, centre[1] + radii[1], 0)))
    return dataclasses.replace(mesh, points=mesh.points + np.array([0.0, 0.0, centre[2]]))


def left_arm_part(n_rings=44, n_around=24):
    """Left arm and flattened hand, one straight capped tube along :data:`ARM_DIR`."""
    length = _ARM_KEYS[-1, 0]
    s = np.linspace(0.0, length, n_rings)
    centers = _ARM_START + s[:, None] * ARM_DIR
    a = _smooth(_ARM_KEYS[:, 0], _ARM_KEYS[:, 1])(s)
    b = _smooth(_ARM_KEYS[:, 0], _ARM_KEYS[:, 2])(s)
    # Wide axis of the hand along the character's front-back axis (+Z).
    return tube(centers, a, b, ARM_DIR, (0, 0, 1), n_around,
                (_ARM_START, _ARM_START + (length + 0.005) * ARM_DIR))


def left_leg_part(n_rings=48, n_around=24):
    """Left thigh and shin, a capped tube straight down from inside the pelvis."""
    ys = np.linspace(_LEG_KEYS[0, 0], _LEG_KEYS[-1, 0], n_rings)
    r = _smooth(_LEG_KEYS[::-1, 0], _LEG_KEYS[::-1, 1])(ys)
    centers = np.stack([np.full_like(ys, _LEG_X), ys, np.zeros_like(ys)], axis=1)
    return tube(centers, r, r, (0, -1, 0), (1, 0, 0), n_around,
                ((_LEG_X, ys[0] + 0.005, 0), (_LEG_X, ys[-1] - 0.02, 0)))


def left_foot_part(n_rings=20, n_around=20):
    """Left foot, a capped tube from heel to toe along +Z."""
    keys = _FOOT_KEYS
    zs = np.linspace(keys[0, 0], keys[-1, 0], n_rings)
    y, a, b = (_smooth(keys[:, 0], keys[:, i])(zs) for i in (1, 2, 3))
    centers = np.stack([np.full_like(zs, _LEG_X), y, zs], axis=1)
    return tube(centers, a, b, (0, 0, 1), (1, 0, 0), n_around,
                ((_LEG_X, y[0], zs[0] - 0.01), (_LEG_X, y[-1], zs[-1] + 0.01)))


def _mirror_candidates(names):
    """Right-side counterpart of a candidate joint set."""
    return tuple(_mirror_name(n) for n in names)


#: Body parts with the joints an artist would let influence them. The sets
#: stop legs from pulling on each other and arms from pulling on the ribs.
_TORSO_JOINTS = ("Hips", "Spine", "Spine1", "Spine2", "Neck", "LeftShoulder",
                 "RightShoulder", "LeftUpLeg", "RightUpLeg")
_ARM_JOINTS = ("Spine2", "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand")
_LEG_JOINTS = ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot")
_FOOT_JOINTS = ("LeftLeg", "LeftFoot", "LeftToeBase")


def body_parts():
    """List of (name, Mesh, candidate joint names) making up the body."""
    arm, leg, foot = left_arm_part(), left_leg_part(), left_foot_part()
    return [
        ("torso", torso_shell(0.835, 1.485, 56, 48, caps=True), _TORSO_JOINTS),
        ("neck", neck_part(), ("Spine1", "Spine2", "Neck", "Head")),
        ("head", head_part(), ("Neck", "Head")),
        ("left_arm", arm, _ARM_JOINTS),
        ("right_arm", mirrored(arm), _mirror_candidates(_ARM_JOINTS)),
        ("left_leg", leg, _LEG_JOINTS),
        ("right_leg", mirrored(leg), _mirror_candidates(_LEG_JOINTS)),
        ("left_foot", foot, _FOOT_JOINTS),
        ("right_foot", mirrored(foot), _mirror_candidates(_FOOT_JOINTS)),
    ]


# --------------------------------------------------------------------------------------
# Skin weights
# --------------------------------------------------------------------------------------

#: Falloff exponent of the inverse-distance weights: high enough that a vertex
#: mid-bone is ~99 % that bone, low enough to blend over a few cm at joints.
_FALLOFF_POWER = 6.0
#: Added to distances (m) so the weights stay finite and smooth near the bones.
_FALLOFF_EPS = 0.01


def segment_distances(points, heads, tails):
    """Distance from each point to each segment, shape (points, segments)."""
    d = tails - heads
    rel = points[:, None, :] - heads[None, :, :]
    t = np.clip(np.sum(rel * d, axis=2) / np.sum(d * d, axis=1), 0.0, 1.0)
    return np.linalg.norm(rel - t[:, :, None] * d[None, :, :], axis=2)


def part_weights(points, skeleton, candidates):
    """Dense (points, joints) weights from bone-segment distance falloff.

    Only ``candidates`` may influence the part; within them the weight is
    ``(d + eps)^-p``, which is continuous in space, so blends across elbows,
    knees, shoulders and hips are smooth.
    """
    cols = [skeleton.index(n) for n in candidates]
    dist = segment_distances(points, skeleton.heads[cols], skeleton.tails[cols])
    w = (dist + _FALLOFF_EPS) ** -_FALLOFF_POWER
    dense = np.zeros((len(points), len(skeleton.names)))
    dense[:, cols] = w / w.sum(axis=1, keepdims=True)
    return dense


def top_influences(dense, k=MAX_INFLUENCES, decimals=WEIGHT_DECIMALS):
    """Keep the ``k`` largest weights per row, sorted descending, summing to 1.

    Weights are rounded, and the largest one absorbs the rounding error so
    every row sums to 1 as exactly as float32 allows. Padding slots (fewer
    candidates than ``k``) get index 0 and weight 0, as UsdSkel recommends.
    """
    order = np.argsort(-dense, axis=1, kind="stable")[:, :k]
    weights = np.take_along_axis(dense, order, axis=1)
    weights = np.round(weights / weights.sum(axis=1, keepdims=True), decimals)
    weights[:, 0] = 1.0 - weights[:, 1:].sum(axis=1)
    # Near-ties (left/right at the crotch) can swap after rounding: sort again.
    resort = np.argsort(-weights, axis=1, kind="stable")
    order = np.take_along_axis(order, resort, axis=1)
    weights = np.take_along_axis(weights, resort, axis=1)
    order[weights <= 0.0] = 0
    weights[weights <= 0.0] = 0.0
    return order.astype(np.int32), weights.astype(np.float32)


def body_mesh_and_weights(skeleton):
    """The whole body as one Mesh with (indices, weights) of shape (n, 4)."""
    parts = body_parts()
    mesh = concatenate([m for _, m, _ in parts])
    dense = np.concatenate([part_weights(m.points, skeleton, c) for _, m, c in parts])
    return mesh, top_influences(dense)


# --------------------------------------------------------------------------------------
# Garments (all in skeleton space = world space at rest; placed later)
# --------------------------------------------------------------------------------------


def _smoothstep(x):
    """C1 ramp from 0 (x <= 0) to 1 (x >= 1)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _near_upper_arms(points, radius):
    """True where a point is within ``radius`` of either upper arm's axis."""
    heads = np.array([_ARM_START, _mirror_point(_ARM_START)])
    elbow = _ARM_START + 0.33 * ARM_DIR
    tails = np.array([elbow, _mirror_point(elbow)])
    return segment_distances(points, heads, tails).min(axis=1) < radius


def tight_top(body):
    """Sleeveless top 4 mm off the torso, arm holes cut around the shoulders."""
    shell = offset(torso_shell(1.00, 1.465, 36, 64), 0.004)
    shell = without_faces(shell, _near_upper_arms(face_centroids(shell), 0.07))
    return pushed_outside(shell, body, 0.003)


def _sleeve(n_rings=16, n_around=32):
    """Left sleeve: tube around the upper arm past the elbow, cuff slightly flared."""
    s = np.linspace(0.10, 0.42, n_rings)
    r = _smooth(_ARM_KEYS[:, 0], _ARM_KEYS[:, 1])(s) + 0.025 + 0.02 * _smoothstep((s - 0.3) / 0.12)
    return tube(_ARM_START + s[:, None] * ARM_DIR, r, r, ARM_DIR, (0, 0, 1), n_around)


def loose_top(body):
    """T-shirt 2.5 cm off the body whose hem flares to ~11 cm, with sleeves."""
    shell = torso_shell(0.97, 1.465, 40, 64)
    flare = 0.09 * _smoothstep((1.15 - shell.points[:, 1]) / 0.18)
    shell = offset(shell, 0.025 + flare)
    shell = without_faces(shell, _near_upper_arms(face_centroids(shell), 0.075))
    sleeve = _sleeve()
    return pushed_outside(concatenate([shell, sleeve, mirrored(sleeve)]), body, 0.015)


def _crotch_seam(y_waist, gap, n):
    """Trouser crotch seam in the x = 0 plane, back waist -> crotch -> front waist.

    It is the torso's mid-section offset by ``gap`` in its own plane, resampled
    to ``n`` points evenly in arclength.
    """
    ys = np.linspace(y_waist, 0.835, 200)
    back = np.stack([np.zeros_like(ys), ys, -_TORSO_B(ys)], axis=1)
    front = back[::-1] * np.array([1.0, 1.0, -1.0])
    curve = np.concatenate([back, [(0.0, 0.830, 0.0)], front])
    tangent = np.gradient(curve, axis=0)
    normal = np.stack([np.zeros(len(curve)), -tangent[:, 2], tangent[:, 1]], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    curve = curve + gap * normal
    u = _arclength_params(curve, n)
    s = np.linspace(0.0, 1.0, len(curve))
    return np.stack([np.interp(u, s, curve[:, i]) for i in range(3)], axis=1)


def _trouser_leg_rings(gap, n_around=40, y_hem=0.10, y_thigh=0.76, y_waist=1.03):
    """Rings of the left trouser leg from hem to the waist/seam loop, shape (k, n, 3).

    The top loop is half the waist ellipse (outer side) plus the crotch seam,
    so the two legs share the seam and together close the waist: a pair of
    pants with three boundary loops, no internal wall.
    """
    theta = 2.0 * np.pi * np.arange(n_around) / n_around
    q = n_around // 4
    a, b = _TORSO_A(y_waist) + gap, _TORSO_B(y_waist) + gap
    top = np.stack([a * np.cos(theta), np.full(n_around, y_waist), -b * np.sin(theta)], axis=1)
    top[q:3 * q + 1] = _crotch_seam(y_waist, gap, 2 * q + 1)
    top[q], top[3 * q] = (0.0, y_waist, -b), (0.0, y_waist, b)  # seam ends on the waist
    ys = np.linspace(y_hem, y_thigh, 36)
    r = _smooth(_LEG_KEYS[::-1, 0], _LEG_KEYS[::-1, 1])(ys) + gap
    leg = np.stack([_LEG_X + r[:, None] * np.cos(theta), np.repeat(ys[:, None], n_around, 1),
                    -r[:, None] * np.sin(theta)], axis=-1)
    s = np.linspace(0.0, 1.0, 13)[1:, None, None]
    blend = (1.0 - s) * leg[-1] + s * top
    return np.concatenate([leg, blend])


def trousers(body, gap=0.012):
    """Full-length trousers 1.2 cm off the legs and pelvis, welded at the seam."""
    rings = _trouser_leg_rings(gap)
    quads = _ring_faces(len(rings), rings.shape[1])
    left = Mesh(rings.reshape(-1, 3), np.full(len(quads), 4), quads.ravel())
    pants = welded(concatenate([left, mirrored(left)]))
    return pushed_outside(pants, body, 0.008)


def skirt(body, n_rings=28, n_around=72):
    """A-line skirt from the waist to the knees; its hem spans the gap between the legs."""
    ys = np.linspace(1.03, 0.55, n_rings)
    s = (1.03 - ys) / 0.48
    a = (1 - s) * (_TORSO_A(1.03) + 0.02) + s * 0.30
    b = (1 - s) * (_TORSO_B(1.03) + 0.02) + s * 0.26
    centers = np.stack([np.zeros_like(ys), ys, np.zeros_like(ys)], axis=1)
    mesh = tube(centers, a, b, (0, -1, 0), (1, 0, 0), n_around)
    return pushed_outside(mesh, body, 0.015)


def collar(body, n_rings=16, n_around=64):
    """Funnel collar around the neck, flaring ~40 degrees from the neck's surface."""
    ys = np.linspace(1.49, 1.58, n_rings)
    s = (ys - ys[0]) / (ys[-1] - ys[0])
    # 7 cm of flare over 9 cm of height: ~38 degrees away from the neck's normals.
    a = 0.066 + 0.07 * s
    b = 0.062 + 0.07 * s
    return pushed_outside(_revolved(ys, a, b, n_around, (None, None)), body, 0.01)


def hat():
    """Brimmed hat resting on the head (the rigid, already-bound distractor)."""
    profile = np.array([  # (radius, height), bottom to top, solid on the inside
        (0.078, 1.690), (0.150, 1.690), (0.150, 1.702), (0.082, 1.704),
        (0.082, 1.820), (0.060, 1.832),
    ])
    return _revolved(profile[:, 1], profile[:, 0], profile[:, 0], 48,
                     ((0, 1.690, 0), (0, 1.834, 0)))


def floor():
    """Flat 4 m x 4 m floor at y = 0 facing +Y (the distractor outside the SkelRoot)."""
    n = 9
    g = np.linspace(-2.0, 2.0, n)
    x, z = np.meshgrid(g, g, indexing="ij")
    points = np.stack([x.ravel(), np.zeros(n * n), z.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    quads = np.stack([a, a + 1, a + n + 1, a + n], axis=1)
    return Mesh(points, np.full(len(quads), 4), quads.ravel())


# --------------------------------------------------------------------------------------
# USD authoring
# --------------------------------------------------------------------------------------

#: Composed prim paths.
ROOT = "/Character"
SKELETON = f"{ROOT}/Skeleton"
BODY = f"{ROOT}/Body"
HAT = f"{ROOT}/Hat"
GARMENTS = f"{ROOT}/Garments"
FLOOR = "/Floor"

#: Transform on the prim that references the collar asset, as (translate, rotateY deg).
#: The asset's points are authored in that frame's inverse so the collar still
#: sits on the neck.
COLLAR_RIG_TRANSLATE = (0.25, 0.1, -0.3)
COLLAR_RIG_ROTATE_Y = 35.0

#: Per-garment difficulty, authored as prim documentation.
_GARMENT_DOCS = {
    "LooseTop": "Loose top with sleeves, 2.5 cm off the body; the hem flares past the "
                "matching distance, so it must be inpainted.",
    "TightTop": "Tight sleeveless top, 3-4 mm off the torso: the easy case.",
    "Trousers": "Trousers, 1.2 cm off; the crotch seam lies between both legs.",
    "Skirt": "A-line skirt; its hem spans the legs, where closest-point weights tear.",
    "Collar": "Funnel collar standing off the neck; flared so normals fail the angle test.",
}


def _rounded_points(points):
    """float32 Vt points after rounding to :data:`POINT_DECIMALS` (determinism)."""
    return Vt.Vec3fArray.FromNumpy(np.round(points, POINT_DECIMALS).astype(np.float32) + 0.0)


def define_mesh(stage, path, mesh, color, doc=None):
    """Define a polygonal (non-subdivided) Mesh with extent and display colour."""
    prim = UsdGeom.Mesh.Define(stage, path)
    points = _rounded_points(mesh.points)
    prim.CreatePointsAttr(points)
    prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(mesh.counts.astype(np.int32)))
    prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.indices.astype(np.int32)))
    prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    prim.CreateExtentAttr(UsdGeom.PointBased.ComputeExtent(points))
    prim.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set([Gf.Vec3f(*color)])
    if doc:
        prim.GetPrim().SetDocumentation(doc)
    return prim


def _new_stage(path, default_prim=None):
    """An empty stage whose root layer will be saved at ``path`` (Y up, metres).

    A layer already open in this process (e.g. a previous run) is cleared and
    reused, because ``Sdf.Layer.CreateNew`` refuses identifiers it already holds.
    """
    layer = Sdf.Layer.Find(str(path))
    if layer:
        layer.Clear()
    else:
        layer = Sdf.Layer.CreateNew(str(path))
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.LinearUnits.meters)
    if default_prim:
        layer.defaultPrim = default_prim
    return stage


def define_skeleton(stage, skeleton):
    """Skeleton with joints, bindTransforms and the rest pose derived from them."""
    skel = UsdSkel.Skeleton.Define(stage, SKELETON)
    bind = bind_transforms(skeleton)
    skel.CreateJointsAttr(Vt.TokenArray(skeleton.paths))
    skel.CreateJointNamesAttr(Vt.TokenArray(skeleton.names))
    skel.CreateBindTransformsAttr(bind)
    topology = UsdSkel.Topology(Vt.TokenArray(skeleton.paths))
    rest = UsdSkel.ComputeJointLocalTransforms(topology, bind)
    skel.CreateRestTransformsAttr(_matrix_array([np.asarray(m) for m in rest]))
    return skel


def bind_to_skeleton(mesh_prim, joint_indices, joint_weights, constant=False):
    """Apply SkelBindingAPI with influences, ``skel:skeleton`` and an identity bind.

    Interpolation and elementSize are always authored explicitly: unauthored
    interpolation reads as constant and breaks per-vertex influences.
    """
    binding = UsdSkel.BindingAPI.Apply(mesh_prim.GetPrim())
    size = joint_indices.shape[1] if joint_indices.ndim == 2 else len(joint_indices)
    binding.CreateJointIndicesPrimvar(constant, size).Set(
        Vt.IntArray.FromNumpy(joint_indices.ravel().astype(np.int32)))
    binding.CreateJointWeightsPrimvar(constant, size).Set(
        Vt.FloatArray.FromNumpy(joint_weights.ravel().astype(np.float32)))
    binding.CreateSkeletonRel().SetTargets([Sdf.Path(SKELETON)])
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    return binding


def _collar_rig_matrix():
    """numpy (4, 4) local-to-parent matrix of the collar's referencing Xform."""
    stage = Usd.Stage.CreateInMemory()
    rig = UsdGeom.Xform.Define(stage, "/Rig")
    _author_collar_rig_ops(rig)
    return np.asarray(rig.GetLocalTransformation())


def _author_collar_rig_ops(xform):
    """The translate + rotateY ops of the collar rig (one place, used twice)."""
    xform.AddTranslateOp().Set(Gf.Vec3d(*COLLAR_RIG_TRANSLATE))
    xform.AddRotateYOp().Set(COLLAR_RIG_ROTATE_Y)


# --------------------------------------------------------------------------------------
# Layers
# --------------------------------------------------------------------------------------

#: Files written by :func:`write_character`, root layer first.
FILES = ("character.usda", "garments_sublayer.usda", "tight_top.usda", "trousers.usdc",
         "collar.usda")

_SKIN = (0.80, 0.62, 0.50)
_COLORS = {"LooseTop": (0.20, 0.35, 0.70), "TightTop": (0.85, 0.85, 0.80),
           "Trousers": (0.25, 0.25, 0.30), "Skirt": (0.60, 0.15, 0.25),
           "Collar": (0.90, 0.75, 0.20), "Hat": (0.35, 0.20, 0.10), "Floor": (0.5, 0.5, 0.5)}


@dataclasses.dataclass(frozen=True)
class Character:
    """Everything the layers are made of, in skeleton (= world, at rest) space."""

    skeleton: Skeleton
    body: Mesh
    joint_indices: np.ndarray
    joint_weights: np.ndarray
    garments: dict


def build_character():
    """Compute skeleton, weighted body and garments (pure numpy, no USD)."""
    skeleton = joint_table()
    body, (indices, weights) = body_mesh_and_weights(skeleton)
    garments = {
        "LooseTop": loose_top(body),
        "TightTop": tight_top(body),
        "Trousers": trousers(body),
        "Skirt": skirt(body),
        "Collar": collar(body),
    }
    return Character(skeleton, body, indices, weights, garments)


def _write_asset(path, name, mesh):
    """A single-garment asset layer whose default prim is the garment Mesh."""
    stage = _new_stage(path, default_prim=name)
    define_mesh(stage, f"/{name}", mesh, _COLORS[name], _GARMENT_DOCS[name])
    stage.GetRootLayer().Save()


def _write_collar_asset(path, mesh):
    """Collar asset: an Xform with the collar Mesh, points in the rig's local frame."""
    stage = _new_stage(path, default_prim="CollarAsset")
    UsdGeom.Xform.Define(stage, "/CollarAsset")
    rig = _collar_rig_matrix()
    inverse = np.linalg.inv(rig)
    local = mesh.points @ inverse[:3, :3] + inverse[3, :3]
    define_mesh(stage, "/CollarAsset/Collar", dataclasses.replace(mesh, points=local),
                _COLORS["Collar"], _GARMENT_DOCS["Collar"])
    stage.GetRootLayer().Save()


def _write_sublayer(path, mesh):
    """Sublayer that only adds the skirt, over the root layer's Garments group."""
    stage = _new_stage(path)
    stage.OverridePrim(ROOT)
    stage.OverridePrim(GARMENTS)
    define_mesh(stage, f"{GARMENTS}/Skirt", mesh, _COLORS["Skirt"], _GARMENT_DOCS["Skirt"])
    stage.GetRootLayer().Save()


def _define_garment_arcs(stage, character):
    """Garments group: one inline garment and the arcs to the other layers."""
    UsdGeom.Xform.Define(stage, GARMENTS)  # Imageable: UsdSkel.Cache prunes typeless groups
    define_mesh(stage, f"{GARMENTS}/LooseTop", character.garments["LooseTop"],
                _COLORS["LooseTop"], _GARMENT_DOCS["LooseTop"])
    stage.DefinePrim(f"{GARMENTS}/TightTop").GetReferences().AddReference("./tight_top.usda")
    stage.DefinePrim(f"{GARMENTS}/Trousers").GetPayloads().AddPayload("./trousers.usdc")
    rig = UsdGeom.Xform.Define(stage, f"{GARMENTS}/CollarRig")
    rig.GetPrim().GetReferences().AddReference("./collar.usda")
    _author_collar_rig_ops(rig)


def _write_root(path, character):
    """Root layer: SkelRoot with Skeleton, skinned body, rigid hat, garments; floor."""
    stage = _new_stage(path, default_prim=ROOT[1:])
    stage.GetRootLayer().subLayerPaths.append("./garments_sublayer.usda")
    UsdSkel.Root.Define(stage, ROOT)
    define_skeleton(stage, character.skeleton)
    body = define_mesh(stage, BODY, character.body, _SKIN)
    bind_to_skeleton(body, character.joint_indices, character.joint_weights)
    hat_prim = define_mesh(stage, HAT, hat(), _COLORS["Hat"])
    head = np.array([character.skeleton.index("Head")])
    bind_to_skeleton(hat_prim, head, np.array([1.0]), constant=True)
    _define_garment_arcs(stage, character)
    define_mesh(stage, FLOOR, floor(), _COLORS["Floor"])
    stage.GetRootLayer().Save()


def write_character(out_dir):
    """Write every file of :data:`FILES` into ``out_dir``; returns the root layer path.

    Assets are written before the root layer so its arcs resolve while it is
    authored.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    character = build_character()
    _write_asset(out_dir / "tight_top.usda", "TightTop", character.garments["TightTop"])
    _write_asset(out_dir / "trousers.usdc", "Trousers", character.garments["Trousers"])
    _write_collar_asset(out_dir / "collar.usda", character.garments["Collar"])
    _write_sublayer(out_dir / "garments_sublayer.usda", character.garments["Skirt"])
    _write_root(out_dir / "character.usda", character)
    return out_dir / "character.usda"


def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT,
                        help="folder to write the character into (default: %(default)s)")
    args = parser.parse_args(argv)
    root = write_character(args.output)
    print(f"wrote {root}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
