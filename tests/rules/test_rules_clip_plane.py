"""Sutherland-Hodgman against one plane (``clip_polygon_plane``) at its edges: vertices on the
plane are inside (closed half-space), an empty polygon in any shape comes back as (0, 3), and
integer vertices come back as float64 like every other result (``clip_polygon_near`` snaps z in
place, which an integer array would truncate)."""

from __future__ import annotations

import numpy as np
import pytest

from trav.geometry.footprint import clip_polygon_plane

Z = np.array([0.0, 0.0, 1.0])


def test_vertices_on_the_plane_are_inside():
    sq = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(clip_polygon_plane(sq, Z, 0.0), sq)  # an edge on the plane
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]])
    np.testing.assert_array_equal(clip_polygon_plane(tri, Z, 0.0), tri)  # a vertex on it
    # a vertex on the plane, the others on both sides: it is kept once, plus one crossing
    kite = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.5]])
    out = clip_polygon_plane(kite, Z, 0.0)
    want = [[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.5, 0.0, 0.0], [-2.0 / 3.0, 0.0, 0.0], [-1.0, 0.0, 0.5]]
    np.testing.assert_allclose(out, want, atol=1e-12)


@pytest.mark.parametrize("empty", [[], np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3), np.float32)])
def test_an_empty_polygon_is_0_by_3(empty):
    out = clip_polygon_plane(empty, Z, 0.5)
    assert out.shape == (0, 3) and out.dtype == np.float64


def test_a_polygon_wholly_outside_is_0_by_3():
    tri = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, -2.0], [-1.0, 0.0, -0.5]])
    out = clip_polygon_plane(tri, Z, 0.0)
    assert out.shape == (0, 3)


def test_clip_polygon_fov_uses_a_32_sided_cone_by_default():
    from trav.geometry.footprint import clip_polygon_fov

    # a 10 m square at z = 2 m around the cone's 1.6 m radius: what is left is the cone's section
    big = np.array([[-5.0, -5.0, 2.0], [5.0, -5.0, 2.0], [5.0, 5.0, 2.0], [-5.0, 5.0, 2.0]])
    default = clip_polygon_fov(big, 0.8)
    assert default.shape == (32, 3)
    np.testing.assert_array_equal(default, clip_polygon_fov(big, 0.8, sides=32))
    assert clip_polygon_fov(big, 0.8, sides=33).shape == (33, 3)


def test_integer_vertices_come_back_as_float64():
    sq = np.array([[0, 0, 1], [2, 0, 1], [2, 0, 3], [0, 0, 3]])
    inside = clip_polygon_plane(sq, [0, 0, 1], 0)
    assert inside.dtype == np.float64
    np.testing.assert_array_equal(inside, sq)
    cut = clip_polygon_plane(sq, [0, 0, 1], 2)
    assert cut.dtype == np.float64
    np.testing.assert_allclose(cut, [[2, 0, 2], [2, 0, 3], [0, 0, 3], [0, 0, 2]], atol=1e-12)


def test_clip_polygon_fov_keeps_a_triangle_inside_the_cone():
    from trav.geometry.footprint import clip_polygon_fov

    tri = np.array([[0.0, 0.0, 2.0], [0.5, 0.0, 2.0], [0.0, 0.5, 2.0]])  # radius <= 0.25 < 0.8
    np.testing.assert_array_equal(clip_polygon_fov(tri, 0.8), tri)
    cut = clip_polygon_fov(tri + [1.3, 0.0, 0.0], 0.8)  # x from 1.3 to 1.8 at z = 2: partly out
    assert 3 <= len(cut) and np.hypot(cut[:, 0], cut[:, 1]).max() <= 0.8 * 2.0 + 1e-9
