"""The BEV grid's cells at their edges (:class:`~trav.geometry.footprint.BevGrid`: cell
``(row, col)`` covers ``[x0 + row res, x0 + (row + 1) res) x [y0 + col res, ...)``), a 0/1
mask, the geometry points' dtype and shape, and a footprint that reverses."""

from __future__ import annotations

import numpy as np

from trav.geometry.footprint import BevGrid, points_in_mask_bev


def test_bev_cells_are_closed_below_and_open_above():
    """A 2 m x 1 m grid of 0.5 m cells (4 rows, 2 cols) from (0, -0.5): each point's cell by
    hand, the grid's far edges outside, NaN outside (its row/col clipped to 0)."""
    g = BevGrid((0.0, 2.0), (-0.5, 0.5), resolution=0.5)
    assert g.shape == (4, 2)
    xy = np.array([[0.0, -0.5], [0.49, 0.0], [0.5, 0.49], [1.99, -0.01], [2.0, 0.0], [1.0, 0.5],
                   [-0.01, 0.0], [1.0, -0.51], [np.nan, 0.0], [1.0, np.nan]])
    rows, cols, inside = g.index(xy)
    np.testing.assert_array_equal(inside, [1, 1, 1, 1, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(rows[:4], [0, 0, 1, 3])
    np.testing.assert_array_equal(cols[:4], [0, 1, 1, 0])
    # off-grid points are clipped into it (so a mask lookup never fails)
    np.testing.assert_array_equal(rows[4:8], [3, 2, 0, 2])
    np.testing.assert_array_equal(cols[4:8], [1, 1, 1, 0])
    assert rows.dtype == np.int64 and cols.dtype == np.int64 and inside.dtype == bool


def test_points_in_mask_bev_reads_a_0_1_mask_and_answers_bool():
    g = BevGrid((0.0, 2.0), (-0.5, 0.5), resolution=0.5)
    mask = np.zeros((4, 2), np.uint8)
    mask[1, 1] = 1
    pts = np.array([[0.7, 0.2, 5.0], [0.7, -0.2, 5.0], [2.5, 0.2, 5.0]])
    got = points_in_mask_bev(pts, g, mask)
    assert got.dtype == bool
    np.testing.assert_array_equal(got, [True, False, False])


def test_geometry_points_are_float64_xyz_copies():
    from trav.geometry.transforms import geometry_points

    class _Calib:
        T_base_lidar = None

    pts = np.array([[1.0, 2.0, 3.0, 0.5]], np.float32)
    out = geometry_points(pts, _Calib())
    assert out.dtype == np.float64 and out.shape == (1, 3)
    np.testing.assert_array_equal(out, [[1.0, 2.0, 3.0]])
    out[0, 0] = 9.0
    assert pts[0, 0] == 1.0


def test_points_in_footprint_bev_follows_a_reversing_drive():
    """Backing up 10 m along -x (so the footprint's x range starts far below its y range):
    the strip behind the robot is in, also at x = -9 m."""
    from tests import labeler_scene as scene
    from trav.data import Trajectory
    from trav.labelers.common import future_trajectory, points_in_footprint_bev

    x, y = np.meshgrid(np.arange(-11.0, 1.0, 0.05), np.arange(-1.0, 1.0, 0.05))
    pts = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, -1.0), np.zeros(x.size)]).astype(np.float32)
    t = np.arange(0.0, 15.0, 0.1)
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    poses[:, 0, 3] = -1.0 * t
    seq, _ = scene.sequence(traj=Trajectory(t, poses), points=pts)
    frame = seq[0]
    traj = future_trajectory(seq, frame, scene.footprint())
    end = float(traj.poses[-1, 0, 3])
    got = points_in_footprint_bev(frame, traj, h=1.0, r=0.5)
    px, py = pts[:, 0].astype(float), pts[:, 1].astype(float)
    d = np.hypot(np.clip(px, end, 0.0) - px, py)
    inside, outside = d < 0.5 - 0.12, d > 0.5 + 0.2
    assert got[inside].all() and not got[outside].any()
    assert got[inside & (px < -8.5)].sum() > 100


def test_points_in_footprint_bev_with_a_pitched_lidar_works_in_the_base_frame():
    """A LiDAR 1 m up, pitched 20 degrees down (``T_base_lidar``), the base driving 10 m along
    +x: the footprint is the strip x in [0, 10], |y| < r of the gravity-aligned base frame,
    whatever the LiDAR's tilt (in the tilted LiDAR frame the strip would be foreshortened)."""
    import dataclasses

    from tests import labeler_scene as scene
    from trav.data import Trajectory
    from trav.geometry.transforms import invert_se3, transform_points
    from trav.labelers.common import future_trajectory, points_in_footprint_bev

    th = np.deg2rad(20.0)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]]  # pitch down
    T[2, 3] = 1.0
    x, y = np.meshgrid(np.arange(-1.0, 11.0, 0.05), np.arange(-1.5, 1.5, 0.05))
    ground_b = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    pts = np.column_stack([transform_points(invert_se3(T), ground_b), np.zeros(x.size)]).astype(np.float32)
    t = np.arange(0.0, 15.0, 0.1)
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    poses[:, 0, 3] = t
    poses = poses @ T  # T_world_lidar = T_world_base @ T_base_lidar
    seq, _ = scene.sequence(traj=Trajectory(t, poses), points=pts)
    frame = seq[0]
    frame.calib = dataclasses.replace(frame.calib, T_base_lidar=T)
    traj = future_trajectory(seq, frame, scene.footprint())
    end = float(traj.poses[-1, 0, 3])
    got = points_in_footprint_bev(frame, traj, h=1.0, r=0.5)
    px, py = ground_b[:, 0], ground_b[:, 1]
    d = np.hypot(np.clip(px, 0.0, end) - px, py)
    inside, outside = d < 0.5 - 0.12, d > 0.5 + 0.2
    assert got[inside].all() and not got[outside].any()
