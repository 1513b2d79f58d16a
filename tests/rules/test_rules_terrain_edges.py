"""``step_slope``'s defaults and its extra columns, and the BEV footprint's polygon sides."""

from __future__ import annotations

import numpy as np


def _rough_scan(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.normal(-1, 0.03, n)])
    pts[:200, 2] += rng.uniform(0.1, 0.4, 200)
    far = np.column_stack([rng.uniform(80.2, 80.8, 50), rng.uniform(-0.2, 0.2, 50), rng.normal(-1, 0.03, 50)])
    return np.vstack([pts, far])


def test_step_slope_defaults_each_change_the_result():
    """0.2 m cells, a 1-cell neighbourhood, 80 m range, 3 neighbours, the per-point step
    (conf/labeler/ours.yaml's step_cell, step_neighbourhood, max_range, step_rule;
    min_neighbours is the code's)."""
    from trav.geometry.terrain import step_slope

    pts = _rough_scan()
    explicit = {"cell": 0.2, "neighbourhood": 1, "max_range": 80.0, "min_neighbours": 3, "step_rule": "point"}
    s0, a0 = step_slope(pts)
    s1, a1 = step_slope(pts, **explicit)
    np.testing.assert_array_equal(s0, s1)
    np.testing.assert_array_equal(a0, a1)
    for key, other in (("cell", 0.3), ("neighbourhood", 2), ("max_range", 81.0), ("min_neighbours", 4),
                       ("step_rule", "block")):
        s, _ = step_slope(pts, **{**explicit, key: other})
        assert not np.array_equal(np.nan_to_num(s, nan=-1), np.nan_to_num(s0, nan=-1)), key


def test_step_slope_ignores_extra_columns_even_when_they_are_nan():
    """A driver's NaN intensity (4th column) does not drop a point with a finite x, y, z."""
    from trav.geometry.terrain import step_slope

    xyz = _rough_scan()[:3000]
    with_nan = np.column_stack([xyz, np.full(len(xyz), np.nan)])
    s0, a0 = step_slope(xyz)
    s1, a1 = step_slope(with_nan)
    np.testing.assert_array_equal(s0, s1)
    np.testing.assert_array_equal(a0, a1)
    assert np.isfinite(s1).mean() > 0.9


def test_footprint_bev_mask_draws_the_discs_with_n_sides():
    """A square footprint (4 sides) covers less than the default 16-gon of the same radius."""
    from trav.geometry.footprint import BevGrid, footprint_bev_mask

    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[1, 0, 3] = 0.01
    grid = BevGrid((-2.0, 2.0), (-2.0, 2.0), resolution=0.05)
    m16 = footprint_bev_mask(np.eye(4), poses, grid, h=1.0, r=1.0)
    np.testing.assert_array_equal(m16, footprint_bev_mask(np.eye(4), poses, grid, h=1.0, r=1.0, n_sides=16))
    m4 = footprint_bev_mask(np.eye(4), poses, grid, h=1.0, r=1.0, n_sides=4)
    assert m4.sum() < 0.75 * m16.sum()  # a square inscribed in the unit circle: 2 / pi of it


def test_step_slope_keeps_points_at_exactly_max_range_and_survives_an_empty_scan():
    """``max_range`` is inclusive: a flat patch at a horizontal range of exactly 30 m (x = 30,
    y = 0) is scored with max_range 30; a scan with no finite point within range is all NaN."""
    from trav.geometry.terrain import step_slope

    pts = np.array([[30.0, 0.0, -1.0]] * 5)
    step, slope = step_slope(pts, max_range=30.0)
    np.testing.assert_array_equal(step, np.zeros(5))
    assert np.isfinite(slope).all()
    assert np.isnan(step_slope(pts, max_range=29.99)[0]).all()
    empty = np.array([[np.nan, 0.0, -1.0], [100.0, 0.0, -1.0]])
    s, a = step_slope(empty)
    assert s.shape == (2,) and np.isnan(s).all() and np.isnan(a).all()


def test_step_slope_with_min_neighbours_1_scores_a_lone_point():
    from trav.geometry.terrain import step_slope

    pts = np.array([[0.0, 0.0, -1.0], [5.0, 5.0, -1.0], [5.05, 5.05, -0.9]])
    step, _ = step_slope(pts, neighbourhood=0, min_neighbours=1, step_rule="block")
    np.testing.assert_allclose(step, [0.0, 0.1, 0.1], atol=1e-12)
    step, _ = step_slope(pts, neighbourhood=0, min_neighbours=1)  # per point: above the lowest
    np.testing.assert_allclose(step, [0.0, 0.0, 0.1], atol=1e-12)
    assert np.isnan(step_slope(pts, neighbourhood=0, min_neighbours=2)[0][0])


def test_in_field_of_view_takes_any_point_in_front_by_default():
    """``min_depth`` defaults to 0: a point 0.3 m in front on the axis is in view; one at 0 or
    behind is not."""
    from tests.conftest import forward_calib_dict
    from trav.data import Calib
    from trav.geometry.projection import in_field_of_view

    d = forward_calib_dict()
    calib = Calib(np.array(d["K"]), np.array(d["T_cam_lidar"]), tuple(d["image_size"]))
    pts = np.array([[0.0, 0.0, 0.3], [0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [np.nan, 0.0, 2.0]])
    np.testing.assert_array_equal(in_field_of_view(pts, calib), [True, False, False, False])  # NaN: that point only
