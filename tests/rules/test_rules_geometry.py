"""Geometry helpers against values worked out by hand (issue 14's mutation survivors): the
field-of-view cone of a lens, polygon densification, and the camera-plane rasteriser's
documented defaults and pass-through arguments."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.test_camera_plane import calib as _calib  # camera 0.2 m below the LiDAR, along x
from trav.geometry.camera_plane import camera_plane_projection, lidar_camera_plane
from trav.geometry.footprint import _densify, clip_polygon_fov, fov_cone_planes

# -- the field-of-view cone ----------------------------------------------------------------


@pytest.mark.parametrize("rmax, sides", [(1.2, None), (0.7, 7)])
def test_fov_cone_planes_are_the_inscribed_polygonal_cone(rmax, sides):
    """The cone's edges are the rays through (rmax cos phi_i, rmax sin phi_i, 1),
    phi_i = 2 pi i / sides (32 by default); plane i holds edges i and i + 1, its normal is a
    unit vector pointing inward (the optical axis is inside)."""
    n = fov_cone_planes(rmax) if sides is None else fov_cone_planes(rmax, sides)
    k = 32 if sides is None else sides
    assert n.shape == (k, 3)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-12)
    phi = 2 * math.pi * np.arange(k) / k
    edges = np.column_stack([rmax * np.cos(phi), rmax * np.sin(phi), np.ones(k)])
    d = edges @ n.T  # (edge, plane)
    # each edge lies on exactly two planes (its two neighbours) and inside all others
    on = np.abs(d) < 1e-9
    assert (on.sum(axis=1) == 2).all() and (d > -1e-9).all()
    assert ((n @ np.array([0.0, 0.0, 1.0])) > 0).all()
    # inside: just within the inscribed circle of the polygon, between two edges
    mid = phi + math.pi / k
    r_in = rmax * math.cos(math.pi / k) * (1 - 1e-6)
    inner = np.column_stack([r_in * np.cos(mid), r_in * np.sin(mid), np.ones(k)])
    assert ((inner @ n.T) > 0).all()
    # outside: a little beyond each edge's circle point
    outer = edges * np.array([1.001, 1.001, 1.0])
    assert ((outer @ n.T) < 0).any(axis=1).all()


def test_clip_polygon_fov_keeps_the_part_inside_the_cone():
    """A 4 x 4 square on the plane z = 1, clipped by a 4-sided cone of rmax = 1 (the square
    with corners (+-1, 0), (0, +-1)): what stays is that diamond, area 2."""
    square = np.array([[-2, -2, 1], [2, -2, 1], [2, 2, 1], [-2, 2, 1]], float)
    out = clip_polygon_fov(square, 1.0, sides=4)
    assert np.allclose(out[:, 2], 1.0)
    x, y = out[:, 0], out[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area == pytest.approx(2.0, abs=1e-9)
    assert clip_polygon_fov(square, np.inf) is square
    far_off = square + np.array([10.0, 0, 0])
    assert clip_polygon_fov(far_off, 1.0, sides=4).shape == (0, 3)


def test_densify_splits_each_edge_in_order():
    sq = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    expected = [[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [1, 2], [0, 2], [0, 1]]
    np.testing.assert_allclose(_densify(sq, 2), expected)
    tri3 = np.array([[0.0, 0.0, 5.0], [3.0, 0.0, 5.0], [0.0, 3.0, 5.0]])
    out = _densify(tri3, 3)
    assert out.shape == (9, 3)
    np.testing.assert_allclose(out[:4], [[0, 0, 5], [1, 0, 5], [2, 0, 5], [3, 0, 5]])
    np.testing.assert_allclose(_densify(sq, 1), sq)


# -- the camera-plane rasteriser -----------------------------------------------------------



def test_lidar_camera_plane_defaults():
    """Documented defaults: occlusion on, min_depth 0.1 m (a point 0.5 m ahead is kept)."""
    wall = (3.0, 0.0, -0.2, 0.5)        # straight ahead: pixel (24, 32)
    behind = (12.0, -0.3, -0.2, 0.7)    # 12 m away, one pixel to the right: hidden by the wall
    near = (0.5, 0.0, -0.2, 0.9)        # 0.5 m ahead of the camera, at the principal point
    out = lidar_camera_plane(np.array([wall, behind], np.float32), _calib())
    assert out[4, 24, 33] == 0 and out[4, 24, 32] > 0
    near_out = lidar_camera_plane(np.array([near], np.float32), _calib())
    assert near_out[4, 24, 32] == pytest.approx(math.hypot(0.5, 0.2))


def test_lidar_camera_plane_passes_its_arguments_on():
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0.3, 15, 3000), rng.uniform(-4, 4, 3000),
                           rng.uniform(-1.5, 0.5, 3000), rng.uniform(0, 1, 3000)]).astype(np.float32)
    kw = dict(occlusion=True, min_depth=2.0, occlusion_radius=4, occlusion_rel_tol=0.4)
    default = lidar_camera_plane(pts, _calib())
    for key, value in kw.items():  # each setting changes the result on this scan ...
        one = lidar_camera_plane(pts, _calib(), **{key: value, "occlusion": key != "occlusion"})
        ref = camera_plane_projection(pts, _calib(), **{key: value, "occlusion": key != "occlusion"})[0]
        np.testing.assert_array_equal(one, ref)  # ... and is the projection's
        assert not np.array_equal(one, default), key
    buf = np.full((5, 48, 64), 7.0, np.float32)
    got = lidar_camera_plane(pts, _calib(), out=buf)
    assert got is buf
    np.testing.assert_array_equal(buf, default)
