"""Tests of usd_skin_transfer.core.geometry (pure numpy)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from usd_skin_transfer.core import geometry
from usd_skin_transfer.core.matching import vertex_normals
from usd_skin_transfer.errors import MeshError


def test_triangulate_quad_and_pentagon_fan():
    tris = geometry.triangulate([4, 5], [0, 1, 2, 3, 4, 5, 6, 7, 8])
    assert tris.dtype == np.int64
    np.testing.assert_array_equal(tris, [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7], [4, 7, 8]])


def test_triangulate_skips_small_faces_and_holes():
    counts = [3, 2, 4, 3]
    indices = [0, 1, 2, 3, 4, 0, 2, 3, 4, 1, 2, 3]
    tris = geometry.triangulate(counts, indices, hole_indices=[3])
    np.testing.assert_array_equal(tris, [[0, 1, 2], [0, 2, 3], [0, 3, 4]])


@pytest.mark.parametrize("sides", [geometry.FAN_SIDES + 1, geometry.FAN_SIDES + 2, 501, 10_000])
def test_a_polygon_of_many_sides_is_a_strip_covering_it_once_wound_like_it(sides):
    """Beyond FAN_SIDES no point joins more than three triangles (a fan's first joins all)."""
    angle = 2 * np.pi * np.arange(sides) / sides
    points = np.column_stack([np.cos(angle), np.sin(angle)])
    ring = np.random.default_rng(sides).permutation(sides) + 7  # any indices, in polygon order
    tris = geometry.triangulate([2, sides], np.concatenate([[0, 1], ring]))
    assert len(tris) == sides - 2 and set(tris.ravel()) == set(ring)
    where = {v: k for k, v in enumerate(ring)}
    a, b, c = (points[[where[v] for v in tris[:, k]]] for k in range(3))
    signed = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    assert np.all(signed > 0)  # wound like the polygon
    assert np.isclose(signed.sum(), 0.5 * sides * np.sin(2 * np.pi / sides))  # covered once
    assert np.bincount(tris.ravel()).max() <= 3


def test_triangulate_empty():
    assert geometry.triangulate([], []).shape == (0, 3)
    assert geometry.triangulate([4], [0, 1, 2, 3], hole_indices=[0]).shape == (0, 3)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(0, 40), min_size=1, max_size=20))
def test_triangulate_count_matches(counts):
    indices = np.arange(sum(counts))
    tris = geometry.triangulate(counts, indices)
    assert len(tris) == sum(c - 2 for c in counts if c >= 3)
    # every triangle stays inside one face
    face_of = np.repeat(np.arange(len(counts)), counts)
    if len(tris):
        assert (face_of[tris[:, 0]] == face_of[tris[:, 2]]).all()


def test_validate_topology_ok():
    geometry.validate_topology(4, [4], [0, 1, 2, 3], "/M", hole_indices=[0])


@pytest.mark.parametrize("counts, indices, holes, words", [
    ([4], [0, 1, 2], (), "add up to 4 but faceVertexIndices has 3"),
    ([3, -1, 1], [0, 1, 2], (), "negative faceVertexCounts"),
    ([3], [0, 1, 9], (), "outside [0, 4)"),
    ([3], [0, -1, 2], (), "outside [0, 4)"),
    ([3], [0, 1, 2], (1,), "holeIndices"),
])
def test_validate_topology_errors(counts, indices, holes, words):
    with pytest.raises(MeshError) as info:
        geometry.validate_topology(4, counts, indices, "/Char/Shirt", hole_indices=holes)
    assert str(info.value).startswith("</Char/Shirt>: ")
    assert words in str(info.value)


def test_validate_points():
    geometry.validate_points(np.zeros((3, 3)), "/M")
    bad = np.zeros((5, 3))
    bad[1, 0] = np.nan
    bad[3, 2] = np.inf
    with pytest.raises(MeshError, match=r"</M>: 2 of 5 points are NaN or infinite"):
        geometry.validate_points(bad, "/M")
    with pytest.raises(MeshError, match="shape"):
        geometry.validate_points(np.zeros((3, 2)), "/M")


def test_transform_points_row_vector():
    m = np.eye(4)
    m[:3, :3] = [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]   # 90 degrees about z (row-vector)
    m[3, :3] = [10, 0, 0]
    out = geometry.transform_points([[1, 0, 0], [0, 2, 0]], m)
    np.testing.assert_allclose(out, [[10, 1, 0], [8, 0, 0]])


def test_flip_winding_and_normals():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    tris = np.array([[0, 1, 2]])
    # Normals live in matching.vertex_normals (geometry's duplicate was removed).
    np.testing.assert_allclose(vertex_normals(pts, tris), [[0, 0, 1]] * 3)
    np.testing.assert_allclose(vertex_normals(pts, geometry.flip_winding(tris)),
                               [[0, 0, -1]] * 3)


def test_vertex_normals_unused_point_is_zero():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], float)
    n = vertex_normals(pts, np.array([[0, 1, 2]]))
    np.testing.assert_allclose(n[3], 0)


def test_split_in_four_keeps_the_surface_on_a_fin():
    # Two triangles on one edge and a third on it too (a fin): that edge is split once for all three.
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0.5, 0, 1]], dtype=float)
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    P, F4, halved = geometry.split_in_four(V, F)

    def normals(P, F):  # area-weighted face normals
        return 0.5 * np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])

    assert len(P) == len(V) + 7 and len(F4) == 12 and np.array_equal(P[:len(V)], V)
    assert np.allclose(P[len(V):], V[halved].mean(axis=1))
    # Each face's four children cover it and are wound as it is.
    assert np.allclose(normals(P, F4).reshape(4, -1, 3).sum(axis=0), normals(V, F))
    assert (np.einsum("ij,ij->i", normals(P, F4), np.tile(normals(V, F), (4, 1))) > 0).all()
