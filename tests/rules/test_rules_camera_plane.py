"""``camera_plane_projection`` (the rasteriser the datamodule and the predictor call directly):
its documented defaults, its input checks, the (N, 3) form, the ``out`` buffer, and the
projection settings it hands to ``project_points``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.test_camera_plane import calib as _calib  # camera 0.2 m below the LiDAR, along x
from trav.geometry.camera_plane import camera_plane_projection
from trav.geometry.projection import project_points

WALL = (3.0, 0.0, -0.2, 0.5)       # straight ahead: pixel (24, 32)
BEHIND = (12.0, -0.3, -0.2, 0.7)   # 12 m away, one pixel to the right: hidden by the wall
NEAR = (0.5, 0.0, -0.2, 0.9)       # 0.5 m ahead of the camera


def test_defaults_occlusion_on_and_min_depth_0_1():
    out, proj = camera_plane_projection(np.array([WALL, BEHIND], np.float32), _calib())
    assert out[4, 24, 33] == 0 and out[4, 24, 32] > 0
    assert proj.valid.tolist() == [True, False]
    near, proj = camera_plane_projection(np.array([NEAR], np.float32), _calib())
    assert proj.valid.tolist() == [True]
    assert near[4, 24, 32] == pytest.approx(math.hypot(0.5, 0.2))


def test_three_column_points_have_zero_intensity():
    out, _ = camera_plane_projection(np.array([WALL[:3]]), _calib())
    np.testing.assert_allclose(out[:, 24, 32], [3.0, 0.0, -0.2, 0.0, math.hypot(3.0, 0.2)], rtol=1e-6)


@pytest.mark.parametrize("shape", [(5, 2), (5,), (2, 3, 4)])
def test_points_of_the_wrong_shape_are_refused(shape):
    with pytest.raises(ValueError, match=r"points must be \(N, 3\) or \(N, 4\), got shape"):
        camera_plane_projection(np.zeros(shape), _calib())


@pytest.mark.parametrize("bad", [np.zeros((5, 48, 64), np.float64), np.zeros((6, 48, 64), np.float32),
                                 np.zeros((5, 64, 48), np.float32)])
def test_an_out_buffer_of_the_wrong_shape_or_dtype_is_refused(bad):
    with pytest.raises(ValueError, match=r"out must be \(5, 48, 64\) float32"):
        camera_plane_projection(np.array([WALL], np.float32), _calib(), out=bad)


def test_the_out_buffer_is_zeroed_then_filled():
    buf = np.full((5, 48, 64), 7.0, np.float32)
    out, _ = camera_plane_projection(np.array([WALL], np.float32), _calib(), out=buf)
    assert out is buf
    assert (buf[4] > 0).sum() == 1 and buf[4, 24, 32] == pytest.approx(math.hypot(3.0, 0.2))
    rest = buf.copy()
    rest[:, 24, 32] = 0
    assert not rest.any()
    # no point lands: still zeroed
    camera_plane_projection(np.array([[-5.0, 0.0, 0.0, 1.0]]), _calib(), out=buf)
    assert not buf.any()


def test_projection_settings_are_handed_to_project_points():
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0.3, 15, 3000), rng.uniform(-4, 4, 3000),
                           rng.uniform(-1.5, 0.5, 3000), rng.uniform(0, 1, 3000)])
    default = camera_plane_projection(pts, _calib())[1].valid
    for kw in ({"min_depth": 2.0}, {"occlusion_radius": 4}, {"occlusion_rel_tol": 0.4}):
        got = camera_plane_projection(pts, _calib(), **kw)[1].valid
        ref = project_points(pts, _calib(), occlusion=True, **kw).valid
        np.testing.assert_array_equal(got, ref)
        assert not np.array_equal(got, default), kw


def test_the_distance_channel_is_computed_in_double_precision():
    """float32 scans are read as float64 before any arithmetic: the d channel equals the
    float64 norm rounded once to float32 (a float32 norm differs in the last bit for about a
    fifth of these points)."""
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(1, 15, 3000), rng.uniform(-4, 4, 3000),
                           rng.uniform(-1.5, 0.5, 3000), rng.uniform(0, 1, 3000)]).astype(np.float32)
    out, proj = camera_plane_projection(pts, _calib(), occlusion=False)
    has = out[4] > 0
    xyz = out[:3, has].T.astype(np.float64)  # the stored x, y, z are the scan's float32 values
    np.testing.assert_array_equal(out[4, has], np.linalg.norm(xyz, axis=1).astype(np.float32))
    assert (np.linalg.norm(out[:3, has].T, axis=1) != out[4, has]).any()  # the data tells them apart
