"""The labelers' shared steps (:mod:`trav.labelers.common`) on drives the toy scene does not
make: a footprint that leaves the default BEV grid (+-25 m sideways)."""

from __future__ import annotations

import numpy as np

from trav.data import Trajectory


def test_points_in_footprint_bev_follows_a_drive_30_m_sideways():
    """The robot slides 3 m/s along +y (the next 100 poses at 10 Hz: to y = 29.7 m), disc
    radius 0.5 m: the ground points along the whole strip are in, also past the +-25 m of
    :class:`~trav.geometry.footprint.BevGrid`'s default y range, and none 0.2 m beyond it."""
    from tests import labeler_scene as scene
    from trav.labelers.common import future_trajectory, points_in_footprint_bev

    x, y = np.meshgrid(np.arange(-1.0, 1.0, 0.05), np.arange(-1.0, 31.0, 0.05))
    pts = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, -1.0), np.zeros(x.size)]).astype(np.float32)
    t = np.arange(0.0, 15.0, 0.1)
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    poses[:, 1, 3] = 3.0 * t
    seq, _ = scene.sequence(traj=Trajectory(t, poses), points=pts)
    frame = seq[0]
    traj = future_trajectory(seq, frame, scene.footprint())
    end = float(traj.poses[-1, 1, 3])
    assert end > 29.0
    got = points_in_footprint_bev(frame, traj, h=1.0, r=0.5)
    px, py = pts[:, 0].astype(float), pts[:, 1].astype(float)
    d = np.hypot(px, np.clip(py, 0.0, end) - py)  # distance to the driven segment
    inside, outside = d < 0.5 - 0.12, d > 0.5 + 0.2
    assert got[inside].all() and not got[outside].any()
    assert got[inside & (py > 26.0)].sum() > 100
