"""The LiDAR's blind zone (issue 25): the map's geometric baseline when the ground under the
robot is never seen, and the synthetic LiDAR that has such a zone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.test_mapping import RES, at, grid_scan, pose
from trav.deploy.mapping import TraversabilityMap

BLIND = 2.5  # m: no return closer to the sensor than this (min range + the robot's body)


def rough(x, y):
    """Rough, flat ground 1 m under the sensor: grass / gravel-like bumps of a few cm (steps of
    about 0.18 m and slopes of 3-4 degrees over the map's 1 m window), the same everywhere."""
    z = 0.06 * np.sin(3.1 * x + 0.4) * np.sin(2.7 * y + 1.1) + 0.04 * np.sin(7.3 * x + 2.9 * y)
    return -1.0 + z + 0.02 * np.sin(17.0 * x) * np.cos(13.0 * y)


def box_beside(x, y):
    """``rough`` with a 0.5 m box (1 m x 1 m) beside the robot's path, 4 m ahead and 1.5 m left."""
    return np.where((np.abs(x - 4.0) < 0.5) & (np.abs(y - 1.5) < 0.5), rough(x, y) + 0.5, rough(x, y))


def blind_scan(z_of_xy, lo=-8.0, hi=8.0) -> np.ndarray:
    pts = grid_scan(z_of_xy, lo, hi)
    return pts[np.hypot(pts[:, 0], pts[:, 1]) >= BLIND]


def ground_cells(m: TraversabilityMap, L: dict, far: float = 6.0) -> np.ndarray:
    """geo_trav of the valued cells of the rough ground farther than 0.7 m from the box."""
    X, Y = m.cell_centres()
    away = (np.abs(X - 4.0) > 1.2) | (np.abs(Y - 1.5) > 1.2)
    g = L["geo_trav"][(np.hypot(X, Y) < far) & away]
    return g[np.isfinite(g)]


def test_rough_ground_with_a_blind_zone_is_free_from_the_first_scan_and_a_box_stays_an_obstacle():
    pts = blind_scan(box_beside)
    m = TraversabilityMap(size=20.0, resolution=RES)  # defaults: baseline=driven (-> ring)
    m.update_points(pts, pose(), lidar_height=1.0)
    L = m.layers()
    assert m.baseline_source == "ring" and 0.1 < m.b_step < 0.3  # nothing under the robot yet
    g = ground_cells(m, L)
    assert len(g) > 1000 and (g >= 0.5).mean() > 0.95
    assert at(m, L, "geo_trav", 4.05, 1.55) < 0.2  # the box
    assert at(m, L, "geo_trav", 3.45, 1.55) < 0.2  # its edge
    # what the first version did here: nothing under the robot, so b_g = 0 and the ground's
    # ordinary roughness read as steps
    z = TraversabilityMap(size=20.0, resolution=RES, baseline="zero")
    z.update_points(pts, pose(), lidar_height=1.0)
    assert (ground_cells(z, z.layers()) >= 0.5).mean() < 0.2


def test_no_baseline_is_unknown_not_zero():
    far = grid_scan(lambda x, y: np.full_like(x, -1.0), -9.0, 9.0)
    far = far[np.hypot(far[:, 0], far[:, 1]) > 8.0]  # only ground beyond every baseline rule's reach
    m = TraversabilityMap(size=20.0, resolution=RES)
    m.update_points(far, pose(), lidar_height=1.0)
    L = m.layers()
    assert m.baseline_source == "none" and np.isnan(m.b_step) and np.isnan(m.b_slope)
    assert (L["observed_count"] > 0).sum() > 1000 and np.isnan(L["geo_trav"]).all()
    assert np.isnan(L["trav"][np.isnan(L["sem_trav"])]).all()  # unknown in the fused layer too
    for rule in ("footprint", "ring"):  # each rule alone has no cells either
        r = TraversabilityMap(size=20.0, resolution=RES, baseline=rule)
        r.update_points(far, pose(), lidar_height=1.0)
        assert r.baseline_source == "none" and np.isnan(r.layers()["geo_trav"]).all()
    z = TraversabilityMap(size=20.0, resolution=RES, baseline="zero")
    z.update_points(far, pose(), lidar_height=1.0)
    assert z.b_step == 0.0 and np.isfinite(z.layers()["geo_trav"]).sum() > 1000


def test_driven_baseline_remembers_the_ground_as_seen_before_the_robot_got_there():
    m = TraversabilityMap(size=20.0, resolution=RES)
    ring_b = None
    for k in range(7):  # 0.5 m per scan, each scan blind around the sensor
        m.update_points(blind_scan(lambda x, y, k=k: rough(x + 0.5 * k, y)), pose(0.5 * k), lidar_height=1.0)
        ring_b = m.b_step if k == 0 else ring_b
        assert m.baseline_source in ("ring", "driven")
    # by now the robot has driven 3 m over cells the map saw ahead of it (from >= 2.5 m away)
    assert m.baseline_source == "driven"
    X, Y = m.cell_centres()
    L = m.layers()
    d2 = (X - 3.0) ** 2 + Y ** 2
    assert np.isfinite(L["elevation"][d2 < 0.25]).all()  # under the robot now: remembered, not seen
    assert m.b_step == pytest.approx(ring_b, rel=0.5)  # the same ground, by either rule
    g = ground_cells(m, L, far=10.0)
    assert (g >= 0.5).mean() > 0.95


def test_baseline_option_is_checked():
    with pytest.raises(ValueError, match="driven, ring, footprint, zero"):
        TraversabilityMap(baseline="under")


# ---- the synthetic LiDAR's blind zone --------------------------------------------------------

def test_robot_body_blocks_the_steep_beams_only():
    from trav.datasets.synthetic.sensors import body_blocks

    d = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [np.cos(0.6), 0.0, -np.sin(0.6)],
                  [np.cos(0.2), 0.0, -np.sin(0.2)], [0.0, np.cos(0.6), -np.sin(0.6)]])
    t = np.array([1.0, np.inf, 2.0, 5.0, 2.0])
    # body 1.1 x 0.8 x 0.8 m under a LiDAR 1 m up: its top is 0.2 m below the sensor, its front
    # 0.55 m ahead (a beam 34 deg down enters it, one 11 deg down passes), its side 0.4 m
    got = body_blocks(d, t, (1.1, 0.8, 0.8), 1.0)
    np.testing.assert_array_equal(got, [True, False, True, False, True])
    assert not body_blocks(d[:1], np.array([0.1]), (1.1, 0.8, 0.8), 1.0)[0]  # hit before the body
    with pytest.raises(ValueError, match="lidar_height"):
        body_blocks(d, t, (1.1, 0.8, 1.2), 1.0)


def test_default_synthetic_lidar_never_sees_the_ground_around_the_robot():
    from trav.datasets.synthetic.generate import SynthParams, render_frame, sequence_world

    p = SynthParams(num_sequences=1, test_sequences=0, frames_per_sequence=1, future_seconds=2.0,
                    image_size=(64, 40), lidar_azimuth_steps=256)
    assert p.robot_body == (1.1, 0.8, 0.8) and p.lidar_min_range == 0.8  # on by default
    world, _, poses, idx = sequence_world(p, 0)
    near = {}
    for body in (p.robot_body, None):
        q = SynthParams(**{**p.__dict__, "robot_body": body})
        _, _, pts, _ = render_frame(q, world, poses[idx[0]], 0, 0)
        ahead = (pts[:, 0] > 0) & (np.abs(pts[:, 1]) < 0.4)
        near[body is not None] = float(pts[ahead, 0].min())
    assert near[True] > 2.5 > near[False]  # the body hides the ground ahead that the lowest beam would see
    with pytest.raises(ValueError, match="robot_body"):
        SynthParams(robot_body=(1.0, 0.8, 1.5))


# ---- the real frame: RELLIS-3D's sample (../shared; skipped in a user's clone) -----------------

def test_rellis_frame_geo_layer_separates_ground_and_obstacles(shared_dir: Path):
    from experiments.map_blind_zone import rellis_row

    root = shared_dir / "data" / "rellis-3d-sample"
    if not (root / "Rellis-3D").is_dir():
        pytest.skip(f"RELLIS-3D sample not found at {root}")
    r = rellis_row(root, {})
    # measured 85.3 / 98.5 / 0.967 (b_g = 0 gave 69.8 / 99.9 / 0.964): better, but short of the
    # issue's 90% of traversable points above 0.5 (docs/deploy.md says so)
    assert r["trav_above"] > 0.8 and r["obst_below"] >= 0.9 and r["auc"] >= 0.96


def test_cell_step_keeps_the_box_an_obstacle_without_widening_it():
    pts = blind_scan(box_beside)
    L = {}
    for rule in ("window", "cell"):
        m = TraversabilityMap(size=20.0, resolution=RES, step=rule)
        m.update_points(pts, pose(), lidar_height=1.0)
        L[rule] = (m, m.layers())
    for rule, (m, lay) in L.items():
        assert at(m, lay, "geo_trav", 4.05, 1.55) < 0.2, rule  # the box, either way
        assert at(m, lay, "geo_trav", 3.55, 1.55) < 0.2, rule  # its first cell
    m, lay = L["window"]
    assert at(m, lay, "geo_trav", 3.25, 1.55) < 0.2  # ground 0.25 m from it: the box's step (window)
    m, lay = L["cell"]
    assert at(m, lay, "geo_trav", 3.25, 1.55) > 0.5  # ... its own (cell)
    assert (ground_cells(m, lay) >= 0.5).mean() > 0.95
    with pytest.raises(ValueError, match="window, cell"):
        TraversabilityMap(step="max")


def test_rellis_grass_is_limited_by_the_obstacles_window(shared_dir: Path):
    """docs/deploy.md "What limits grass": the step fails, and the points with an obstacle-class
    cell in their window bound the share below the issue's 90%."""
    from experiments.map_blind_zone_grass import diagnose

    root = shared_dir / "data" / "rellis-3d-sample"
    if not (root / "Rellis-3D").is_dir():
        pytest.skip(f"RELLIS-3D sample not found at {root}")
    d = diagnose(root, {})
    T, low, ob, s = d["T"], d["low"], d["ob_win"], d["s"]
    assert (d["t_step"][low] < 0.5).mean() > 0.95
    assert (s[T & ~ob] > 0.5).mean() > 0.9 > (s[T & ob] > 0.5).mean() + 0.5
    assert ((T & ~ob).sum() + (T & ob & (s > 0.5)).sum()) / T.sum() < 0.9
