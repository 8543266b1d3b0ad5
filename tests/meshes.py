"""Small deterministic meshes and weights for numeric tests (no USD)."""

import numpy as np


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
    W = np.exp(-((V[:, 1:2] - centers) ** 2) / 0.05)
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
