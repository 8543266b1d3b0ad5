"""Deterministic synthetic body / garment pairs for benchmarks and quality checks.

The body is a closed, star-shaped torso (hips / waist / chest / shoulders
profile, elliptic cross-section, seeded smooth bumps, flat superellipse caps)
meshed like a UV sphere.  Joints sit on rings inside it (4 per ring); its
weights are Gaussians of the distance to each joint made sparse
*continuously* (subtract the 5th largest, clip, normalise), so every vertex has
at most 4 influences and the weights stay smooth.

The garment is an open tube on a jittered (phi, z) grid around the torso with
labelled regions that exercise every branch of the method:

* ``tight``  : 8 mm off the body, matches;
* ``skirt``  : flares to +25 cm at the hem, beyond D in its lower part;
* ``folds``  : a band of 12 asymmetric vertical folds whose steep flanks make
  more than 30 degrees with the body (gentle flanks less);
* ``patch``  : a chest patch whose triangles have reversed winding.

Everything is vectorised; ``make_case(1_000_000)`` takes a couple of seconds.
Same arguments, same arrays.
"""

import numpy as np
from scipy.interpolate import CubicSpline

#: Torso height (m) and the profile radius at control heights (m).
HEIGHT = 0.70
_PROFILE_Z = np.array([0.00, 0.10, 0.20, 0.30, 0.45, 0.60, 0.70])
_PROFILE_R = np.array([0.15, 0.17, 0.155, 0.13, 0.16, 0.18, 0.13])
#: Elliptic cross-section: x and y semi-axes per unit radius (+y is the front).
AXES = (1.15, 0.80)
#: Exponent of the superellipse caps.
CAP_POWER = 8.0

#: Garment layout (heights in m).
GARMENT_Z = (0.04, 0.62)
TIGHT_OFFSET = 0.008
SKIRT_TOP, SKIRT_FLARE, SKIRT_POWER = 0.30, 0.25, 1.5
FOLD_Z, FOLD_COUNT = (0.31, 0.44), 12
#: Pleat shape: the steep flank takes FOLD_STEEP_FRACTION of a period at slope
#: FOLD_STEEP_SLOPE (45 deg); the gentle flank takes the rest (about 23 deg).
FOLD_STEEP_FRACTION, FOLD_STEEP_SLOPE = 0.3, 1.0
PATCH_Z, PATCH_HALF_ANGLE = (0.46, 0.56), 0.4
#: Common sizes of the benchmark cases.
SIZES = {"10k": 10_000, "50k": 50_000, "200k": 200_000, "1M": 1_000_000}


def _bumps(rng, count=12):
    """Random smooth bumps: (count, 4) rows of (phi, z, amplitude m, width m)."""
    return np.column_stack([
        rng.uniform(0, 2 * np.pi, count),
        rng.uniform(0.05, HEIGHT - 0.05, count),
        rng.uniform(-0.008, 0.008, count),
        rng.uniform(0.04, 0.08, count),
    ])


def _radius(phi, z, bumps):
    """Torso radius (before the elliptic axes) at (phi, z), caps excluded.

    Parameters
    ----------
    phi, z : (n,) float arrays
    bumps : (k, 4) float array from :func:`_bumps`

    Returns
    -------
    (n,) float array
    """
    R = CubicSpline(_PROFILE_Z, _PROFILE_R)(z)
    for phi_k, z_k, amp, width in bumps:
        dphi = np.angle(np.exp(1j * (phi - phi_k)))      # periodic difference
        d2 = (dphi * 0.15) ** 2 + (z - z_k) ** 2
        R = R + amp * np.exp(-d2 / (2 * width * width))
    return R


def _cap(z):
    """Superellipse cap factor in [0, 1]: 1 in the middle, 0 at both poles."""
    u = np.abs(2 * z / HEIGHT - 1)
    return np.clip(1 - u ** CAP_POWER, 0, 1) ** (1 / CAP_POWER)


def _arc(R, phi):
    """ds/dphi of the ellipse with semi-axes AXES * R, (n,) array."""
    a, b = AXES
    return np.hypot(a * R * np.sin(phi), b * R * np.cos(phi))


def _position(phi, z, R, offset):
    """Points (n, 3) at (phi, z) on the ellipse AXES * R grown radially by offset."""
    a, b = AXES
    return np.column_stack([(a * R + offset) * np.cos(phi), (b * R + offset) * np.sin(phi), z])


def _grid_faces(n_rows, n_cols, first=0):
    """Triangles (2*(n_rows-1)*n_cols, 3) of a grid periodic in columns, outward.

    Vertex (i, j) is ``first + i * n_cols + j``; rows go up in z, columns go
    counter-clockwise in phi seen from above.
    """
    i, j = np.meshgrid(np.arange(n_rows - 1), np.arange(n_cols), indexing="ij")
    a = first + i * n_cols + j
    b = first + i * n_cols + (j + 1) % n_cols
    c = b + n_cols
    d = a + n_cols
    tri = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], axis=2)
    return tri.reshape(-1, 3).astype(np.int64)


def make_body(n_body=50_000, seed=0):
    """The torso mesh.

    Parameters
    ----------
    n_body : int
        Approximate vertex count.
    seed : int
        Seed of the bumps.

    Returns
    -------
    V : (nb, 3) float64 array
    F : (2*nb - 4, 3) int64 array
        Closed, consistently outward-oriented triangles.
    bumps : (k, 4) float array
        The bumps, shared with the garment.
    """
    rng = np.random.default_rng(seed)
    bumps = _bumps(rng)
    n_cols = max(8, int(round(np.sqrt(n_body * 1.36))))
    n_rows = max(3, int(round((n_body - 2) / n_cols)))
    s = (np.arange(n_rows) + 0.5) / n_rows
    z_rows = HEIGHT * (s - 0.6 * np.sin(2 * np.pi * s) / (2 * np.pi))   # denser near the caps
    phi_cols = 2 * np.pi * np.arange(n_cols) / n_cols
    z, phi = np.meshgrid(z_rows, phi_cols, indexing="ij")
    z, phi = z.ravel(), phi.ravel()
    R = _radius(phi, z, bumps) * _cap(z)
    V = np.vstack([[0.0, 0.0, 0.0], _position(phi, z, R, 0.0), [0.0, 0.0, HEIGHT]])
    ring0 = 1 + np.arange(n_cols)
    ringN = 1 + (n_rows - 1) * n_cols + np.arange(n_cols)
    top = len(V) - 1
    F = np.vstack([
        np.column_stack([np.zeros(n_cols, np.int64), np.roll(ring0, -1), ring0]),
        _grid_faces(n_rows, n_cols, first=1),
        np.column_stack([np.full(n_cols, top), ringN, np.roll(ringN, -1)]),
    ]).astype(np.int64)
    return V, F, bumps


def make_joints(n_joints=50):
    """Joint positions (n_joints, 3) on rings of 4 inside the torso."""
    n_rings = -(-n_joints // 4)
    z = np.repeat(np.linspace(0.05, 0.95, n_rings) * HEIGHT, 4)[:n_joints]
    k = np.repeat(np.arange(n_rings), 4)[:n_joints]
    phi = np.pi / 4 + np.tile(np.arange(4) * np.pi / 2, n_rings)[:n_joints] + 0.3 * k
    R = 0.5 * CubicSpline(_PROFILE_Z, _PROFILE_R)(z)
    return _position(phi, z, R, 0.0)


def make_weights(V, joints, sigma=0.07, max_influences=4):
    """Smooth sparse skin weights.

    Parameters
    ----------
    V : (nb, 3) float array
    joints : (J, 3) float array
    sigma : float
        Gaussian width (m).
    max_influences : int
        Influences kept per vertex.

    Returns
    -------
    (nb, J) float64 array
        Rows sum to 1, at most ``max_influences`` non-zeros per row.
    """
    d2 = ((V[:, None, :] - joints[None, :, :]) ** 2).sum(-1)
    G = np.exp(-(d2 - d2.min(axis=1, keepdims=True)) / (2 * sigma * sigma))
    if G.shape[1] > max_influences:
        cut = np.partition(G, -(max_influences + 1), axis=1)[:, -(max_influences + 1)]
        G = np.clip(G - cut[:, None], 0.0, None)
    return G / G.sum(axis=1, keepdims=True)


def _smoothstep(t):
    """C1 ramp from 0 (t <= 0) to 1 (t >= 1), (n,) array."""
    t = np.clip(t, 0, 1)
    return t * t * (3 - 2 * t)


def _garment_offset(phi, z, R):
    """Radial offset (n,) of the garment from the body's ellipse at (phi, z)."""
    offset = np.full(phi.shape, TIGHT_OFFSET)
    s = np.clip((SKIRT_TOP - z) / (SKIRT_TOP - GARMENT_Z[0]), 0, 1)
    offset += SKIRT_FLARE * s ** SKIRT_POWER
    z0, z1 = FOLD_Z
    t = np.clip((z - z0) / (z1 - z0), 0, 1)
    window = _smoothstep(t / 0.3) * _smoothstep((1 - t) / 0.3)
    pleat = np.interp((FOLD_COUNT * phi / (2 * np.pi)) % 1.0, *_pleat_profile())
    offset += (2 * np.pi / FOLD_COUNT) * _arc(R, phi) * window * pleat
    return offset


def _pleat_profile(samples=4096):
    """One period of the pleat height per unit period length: (u (s+1,), h (s+1,)).

    Its derivative is a smoothed square wave: ``+FOLD_STEEP_SLOPE`` on a fraction
    ``FOLD_STEEP_FRACTION`` of the period, a gentle negative slope elsewhere,
    zero mean, so the height is periodic and >= 0.
    """
    u = np.linspace(0.0, 1.0, samples + 1)
    steep = 0.5 * (1 + np.tanh(12 * (np.cos(2 * np.pi * u) - np.cos(np.pi * FOLD_STEEP_FRACTION))))
    mean = steep[:-1].mean()
    slope = FOLD_STEEP_SLOPE * (steep - mean) / (1 - mean)      # zero mean, steep part ~ +S
    h = np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * np.diff(u))])
    return u, h - h.min()


def make_garment(n_garment, bumps, seed=0):
    """The garment tube.

    Parameters
    ----------
    n_garment : int
        Approximate vertex count.
    bumps : (k, 4) float array
        The body's bumps (the garment follows the body).
    seed : int
        Seed of the jitter.

    Returns
    -------
    V : (n, 3) float64 array
    F : (m, 3) int64 array
        Outward-oriented except the chest patch, which is reversed.
    """
    rng = np.random.default_rng(seed + 1)
    height = GARMENT_Z[1] - GARMENT_Z[0]
    n_cols = max(8, int(round(np.sqrt(n_garment * 1.1 / height))))
    n_rows = max(2, int(round(n_garment / n_cols)))
    dz, dphi = height / (n_rows - 1), 2 * np.pi / n_cols
    i, j = np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij")
    jz = rng.uniform(-0.25, 0.25, i.shape)
    jz[0], jz[-1] = 0.0, 0.0                          # straight hem and neckline
    z = (GARMENT_Z[0] + (i + jz) * dz).ravel()
    phi = ((j + rng.uniform(-0.25, 0.25, j.shape)) * dphi).ravel()
    R = _radius(phi, z, bumps) * _cap(z)
    V = _position(phi, z, R, _garment_offset(phi, z, R))
    F = _grid_faces(n_rows, n_cols)
    front = np.abs(np.angle(np.exp(1j * (phi - np.pi / 2)))) < PATCH_HALF_ANGLE
    in_patch = front & (z > PATCH_Z[0]) & (z < PATCH_Z[1])
    flip = in_patch[F].all(axis=1)
    F[flip] = F[flip][:, ::-1]
    return V, F


def make_case(n_garment, seed=0, n_body=50_000, n_joints=50):
    """One benchmark case.

    Parameters
    ----------
    n_garment : int
        Approximate garment vertex count (10k, 50k, 200k, 1M in the benchmarks).
    seed : int
        Seed of the bumps and the jitter.
    n_body : int
        Approximate body vertex count.
    n_joints : int
        Number of joints (4 per ring).

    Returns
    -------
    V_body : (nb, 3) float64
    F_body : (mb, 3) int64
    W_body : (nb, n_joints) float64, rows sum to 1, <= 4 non-zeros per row
    V_garment : (n, 3) float64
    F_garment : (m, 3) int64
    """
    V_body, F_body, bumps = make_body(n_body, seed)
    W_body = make_weights(V_body, make_joints(n_joints))
    V_garment, F_garment = make_garment(n_garment, bumps, seed)
    return V_body, F_body, W_body, V_garment, F_garment


def parse_size(text):
    """``"10k"`` / ``"1M"`` / ``"2500"`` -> int."""
    text = text.strip()
    if text in SIZES:
        return SIZES[text]
    scale = {"k": 1_000, "K": 1_000, "m": 1_000_000, "M": 1_000_000}.get(text[-1], 1)
    return int(float(text[:-1] if scale > 1 else text) * scale)
