"""The image footprint of a LiDAR mounted pitched and off the base's origin
(``calib.T_base_lidar``): the discs sit on the ground under the base origin, wherever the
LiDAR is and whatever ``h`` says (``h`` is unused then). Checked against the same physical
rig described without ``T_base_lidar``: a level virtual LiDAR 1 m above the base origin,
with the camera's extrinsic re-expressed in it."""

from __future__ import annotations

import numpy as np
import pytest


def _rig() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(T_base_lidar, T_world_base (12, 4, 4), T_base_level)``: the LiDAR 0.4 m ahead of the
    base origin, 1 m up, pitched 20 degrees nose down; the base driving 3.3 m along +x in
    0.3 m steps; the level virtual LiDAR 1 m above the base origin."""
    th = np.deg2rad(20.0)
    T_bl = np.eye(4)
    T_bl[:3, :3] = [[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]]
    T_bl[:3, 3] = (0.4, 0.0, 1.0)
    base = np.tile(np.eye(4), (12, 1, 1))
    base[:, 0, 3] = 0.3 * np.arange(12)
    up = np.eye(4)
    up[2, 3] = 1.0
    return T_bl, base, up


def test_image_footprint_sits_under_the_base_origin_with_a_pitched_offset_lidar():
    from tests.conftest import forward_calib_dict
    from trav.data import Calib
    from trav.geometry.footprint import footprint_image_mask
    from trav.geometry.transforms import invert_se3

    d = forward_calib_dict(320, 240, 200.0)
    K, C = np.array(d["K"]), np.array(d["T_cam_lidar"])  # camera along the LiDAR's x
    T_bl, base, up = _rig()

    rig = Calib(K, C, (320, 240), T_base_lidar=T_bl)
    got = footprint_image_mask(T_bl, base @ T_bl, rig, h=3.0, r=0.4)  # h: deliberately wrong

    level = Calib(K, C @ invert_se3(T_bl) @ up, (320, 240))
    want = footprint_image_mask(up, base @ up, level, h=1.0, r=0.4)

    assert want.sum() > 3000
    np.testing.assert_array_equal(got, want)


def test_bev_footprint_sits_under_the_base_origin_with_a_pitched_offset_lidar():
    """The BEV twin of the test above: the grid is in the base frame with ``T_base_lidar``,
    in the LiDAR frame without; the level virtual LiDAR's xy are the base frame's."""
    from trav.geometry.footprint import BevGrid, footprint_bev_mask

    T_bl, base, up = _rig()
    grid = BevGrid((-2.0, 6.0), (-2.0, 2.0), resolution=0.05)
    got = footprint_bev_mask(T_bl, base @ T_bl, grid, h=3.0, r=0.4, T_base_lidar=T_bl)
    want = footprint_bev_mask(up, base @ up, grid, h=1.0, r=0.4)
    assert want.sum() > 1000
    np.testing.assert_array_equal(got, want)
    rows = np.flatnonzero(want.any(axis=1))  # the strip x in [-0.4, 3.3 + 0.4] of the base frame
    x0, x1 = grid.x_range[0] + rows.min() * 0.05, grid.x_range[0] + (rows.max() + 1) * 0.05
    assert x0 == pytest.approx(-0.4, abs=0.06) and x1 == pytest.approx(3.7, abs=0.06)
