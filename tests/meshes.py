"""Small deterministic meshes and weights for numeric tests (no USD)."""

import numpy as np


def flat_grid(n=9, size=1.0, z=0.0, origin=0.0):
    """A flat (n*n, 3) grid in the xy plane at height z, from ``origin`` to ``origin + size``
    on both axes, normals +z; (V, F)."""
    x, y = np.meshgrid(np.linspace(origin, origin + size, n), np.linspace(origin, origin + size, n), indexing="ij")
    V = np.column_stack([x.ravel(), y.ravel(), np.full(n * n, z)])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    b, c, d = a + n, a + n + 1, a + 1
    F = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])]).astype(np.int64)
    return V, F


def grid_tube(n_around, n_along, radius, height, flare=0.0, y0=0.0, depth=0.8):
    """Open cylinder along +Y, optionally flaring outwards at the bottom.

    Returns
    -------
    V : (n_around*n_along, 3) float64 array
    F : (2*n_around*(n_along-1), 3) int64 array, outward winding
    """
    theta = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    y = np.linspace(0, height, n_along)
    TH, Y = np.meshgrid(theta, y)
    R = radius + flare * np.clip((0.3 * height - Y) / (0.3 * height), 0, None)
    # Elliptic (depth < 1) like a torso, so the principal axes are well defined.
    V = np.stack([R * np.cos(TH), Y + y0, depth * R * np.sin(TH)], -1).reshape(-1, 3)
    F = []
    for i in range(n_along - 1):
        for j in range(n_around):
            a, b = i * n_around + j, i * n_around + (j + 1) % n_around
            F += [[a, a + n_around, b], [b, a + n_around, b + n_around]]
    return V, np.array(F, dtype=np.int64)


def body_weights(V, n_joints=4, height=1.0):
    """Smooth weights along Y: (n, n_joints), rows sum to 1."""
    centers = np.linspace(0, height, n_joints)
    W = np.exp(-np.minimum((V[:, 1:2] - centers) ** 2 / 0.05, 700.0))  # points far off stay finite
    return W / W.sum(axis=1, keepdims=True)


def tube_body():
    """A round tube body of radius 0.15 along +Y with 4 joints: (n,3) points, (m,3) faces, (n,4) weights."""
    Vb, Fb = grid_tube(48, 40, 0.15, 1.0, depth=1.0)
    return Vb, Fb, body_weights(Vb)


def body_and_garment():
    """A tube body with 4 joints and a looser, partly flared tube garment."""
    Vb, Fb = grid_tube(40, 40, 0.15, 1.0)
    Wb = body_weights(Vb)
    Vg, Fg = grid_tube(48, 40, 0.16, 0.8, flare=0.2, y0=0.1)
    return Vb, Fb, Wb, Vg, Fg


def rotation(axis, degrees):
    """(3,3) rotation matrix about a unit axis (column-vector convention)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    a = np.radians(degrees)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def ring_strip(ring_a, ring_b):
    """Quads between two index rings of equal length, as triangles (a -> b winding)."""
    n = len(ring_a)
    F = []
    for j in range(n):
        a0, a1, b0, b1 = ring_a[j], ring_a[(j + 1) % n], ring_b[j], ring_b[(j + 1) % n]
        F += [[a0, b0, a1], [a1, b0, b1]]
    return F


def sphere(centre, radius, n_lat=12, n_lon=24):
    """A closed latitude-longitude sphere, outward winding: (n,3) points, (m,3) faces."""
    lat = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    ring = np.stack([np.sin(lat)[:, None] * np.cos(lon), np.cos(lat)[:, None] + 0 * lon,
                     np.sin(lat)[:, None] * np.sin(lon)], axis=-1).reshape(-1, 3)
    V = np.vstack([[0, 1, 0], ring, [0, -1, 0]]) * radius + centre
    south, idx = len(V) - 1, 1 + np.arange(len(ring)).reshape(len(lat), n_lon)
    F = [[0, idx[0, (j + 1) % n_lon], idx[0, j]] for j in range(n_lon)]
    for i in range(len(lat) - 1):
        F += ring_strip(idx[i + 1], idx[i])
    F += [[south, idx[-1, j], idx[-1, (j + 1) % n_lon]] for j in range(n_lon)]
    return V, np.asarray(F, dtype=np.int64)


def ring(radius, y, n_around):
    """(n_around, 3) points on a circle of ``radius`` round the Y axis at height ``y``."""
    theta = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    return np.stack([radius * np.cos(theta), np.full_like(theta, y), radius * np.sin(theta)], 1)


def hemmed_tube(n_around=48, n_outer=30, n_facing=8, radius=0.16, facing_radius=0.153, y0=0.1, height=0.7):
    """A tube (outer layer) whose hem folds inwards into a facing that climbs up inside it.

    Returns
    -------
    V : (n,3) float array
    F : (m,3) int array, consistently wound, outer normals outwards
    facing : (n,) bool array, the inner layer (facing the body)
    """
    outer_y = np.linspace(y0, y0 + height, n_outer)
    facing_y = np.linspace(y0, y0 + 0.2 * height / 0.7, n_facing)
    V = np.vstack([ring(radius, y, n_around) for y in outer_y] + [ring(facing_radius, y, n_around) for y in facing_y])
    rings = np.arange(len(V)).reshape(-1, n_around)
    F = []
    for i in range(n_outer - 1):  # outer layer: outward winding as grid_tube's
        F += ring_strip(rings[i], rings[i + 1])
    F += ring_strip(rings[n_outer], rings[0])  # the fold at the hem
    for i in range(n_outer, n_outer + n_facing - 1):  # the facing, wound the other way
        F += ring_strip(rings[i + 1], rings[i])
    facing = np.zeros(len(V), dtype=bool)
    facing[n_outer * n_around:] = True
    return V, np.asarray(F, dtype=np.int64), facing
