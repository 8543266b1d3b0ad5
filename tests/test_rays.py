"""Rays cast at a mesh: first hits against a brute-force cast, the face culling, and which rays enter."""

import numpy as np
import pytest

from meshes import grid_tube, sphere
from usd_skin_transfer.core import rays
from usd_skin_transfer.core.matching import face_normals


def _brute_first_hits(V, F, origins, directions, max_t):
    """Möller-Trumbore against every triangle: (face, t), -1 / inf where none within max_t."""
    v0, e1, e2 = V[F[:, 0]], V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
    faces, ts = [], []
    for o, d in zip(origins, directions):
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - v0
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t <= max_t)
        if hit.any():
            k = np.flatnonzero(hit)[np.argmin(t[hit])]
            faces.append(k)
            ts.append(t[k])
        else:
            faces.append(-1)
            ts.append(np.inf)
    return np.array(faces), np.array(ts)


def ray_queries(seed, n):
    rng = np.random.default_rng(seed)
    origins = rng.uniform([-0.2, 0.1, -0.2], [0.2, 0.9, 0.2], size=(n, 3))
    directions = rng.normal(size=(n, 3))
    directions[: n // 10, 1] = 0.0  # some parallel to the rings' planes
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return origins, directions


def test_first_hits_agree_with_a_brute_force_ray_cast():
    V, F = grid_tube(20, 12, 0.3, 1.0)
    target = rays.RayTarget(V, F)
    origins, directions = ray_queries(7, 300)
    for max_t in (0.15, 10.0):
        face, t = target.first_hits(origins, directions, max_t)
        brute_face, brute_t = _brute_first_hits(V, F, origins, directions, max_t)
        assert np.array_equal(np.isfinite(t), np.isfinite(brute_t))
        hit = np.isfinite(t)
        assert np.allclose(t[hit], brute_t[hit], rtol=1e-6, atol=1e-9)  # libigl intersects in single precision
        assert np.all(face[~hit] == -1)
    empty = target.first_hits(np.zeros((0, 3)), np.zeros((0, 3)), 1.0)
    assert empty[0].size == 0 and empty[1].size == 0
    assert rays.RayTarget(V, F[:0]).first_hits(origins, directions, 1.0)[0].max() == -1


@pytest.mark.parametrize("size", [1e-1, 1e-3, 1e-5, 1e3])
def test_first_hits_agree_with_a_brute_force_ray_cast_at_any_size(size):
    # libigl misses triangles of a doubled area below 1e-6: at a thousandth of this tube's
    # size (a dense garment in metres), every one of them.
    V, F = grid_tube(20, 12, 0.3, 1.0)
    origins, directions = ray_queries(7, 300)
    target = rays.RayTarget(V * size, F)
    face, t = target.first_hits(origins * size, directions, 10.0 * size)
    brute_face, brute_t = _brute_first_hits(V, F, origins, directions, 10.0)
    assert np.array_equal(face, brute_face)
    assert np.allclose(t[face >= 0] / size, brute_t[face >= 0], rtol=1e-6)


def test_ray_scale_is_a_power_of_two_only_for_small_triangles():
    V, F = grid_tube(20, 12, 30.0, 100.0)  # in centimetres: doubled areas of 79
    assert rays.ray_scale(V, F) == 1.0 and rays.ray_scale(V, F[:0]) == 1.0
    scale = rays.ray_scale(V * 1e-5, F)
    assert np.log2(scale) == np.round(np.log2(scale))
    assert 1.0 <= np.median(np.linalg.norm(face_normals(V * 1e-5 / scale, F), axis=1)) < 4.0


def test_faces_near_keeps_every_face_a_short_ray_can_reach():
    V, F = grid_tube(40, 30, 0.3, 1.0)
    rng = np.random.default_rng(5)
    points = rng.choice(len(V), 25, replace=False)
    radius = 0.08
    kept = rays.faces_near(V, F, points, radius)
    assert 0 < kept.size < len(F)
    directions = rng.normal(size=(len(points) * 40, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    origins = np.repeat(V[points], 40, axis=0)
    whole, t = rays.RayTarget(V, F).first_hits(origins, directions, radius)
    part, t_part = rays.RayTarget(V, F[kept]).first_hits(origins, directions, radius)
    assert np.array_equal(np.isfinite(t), np.isfinite(t_part))
    assert np.array_equal(whole[whole >= 0], kept[part[part >= 0]])
    # Every face with a corner within the radius of a point is kept.
    close = np.linalg.norm(V[F][:, :, None, :] - V[points][None, None], axis=3).min(axis=(1, 2)) <= radius
    assert np.isin(np.flatnonzero(close), kept).all()


def test_a_ray_enters_a_closed_mesh_from_outside_only():
    V, F = sphere(np.zeros(3), 1.0, n_lat=21, n_lon=24)
    target = rays.RayTarget(V, F)
    origins = np.array([[0.0, 0.0, -3.0], [0.0, 0.1, 0.0], [3.0, 3.0, 3.0]])  # outside, inside, beside
    directions = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    face, _ = target.first_hits(origins, directions, np.inf)
    assert face[0] >= 0 and face[1] >= 0 and face[2] == -1
    assert rays.entering(target, face, directions).tolist() == [True, False, False]
