"""Per-point step/slope and T_geo on hand-made surfaces."""

import numpy as np
import pytest

from trav.geometry import geometric_baseline, geometric_score, step_slope, t_geo


def plane_grid(x0=-5.0, x1=5.0, y0=-5.0, y1=5.0, spacing=0.05):
    xs, ys = np.meshgrid(np.arange(x0, x1, spacing), np.arange(y0, y1, spacing), indexing="ij")
    return xs.ravel(), ys.ravel()


def test_flat_plane_has_zero_step_slope_and_t_geo_one():
    x, y = plane_grid()
    pts = np.stack([x, y, np.full_like(x, -1.5)], axis=1)
    step, slope = step_slope(pts)
    assert np.isfinite(step).all() and np.isfinite(slope).all()
    assert np.abs(step).max() < 1e-12 and slope.max() < 1e-6
    out = geometric_score(pts, np.hypot(x, y) < 2, c_step=0.1, c_slope=0.15)
    np.testing.assert_allclose(out["t_geo"], 1.0, atol=1e-6)


def test_noisy_flat_plane_step_is_small():
    rng = np.random.default_rng(0)
    x, y = plane_grid()
    pts = np.stack([x, y, -1.5 + rng.normal(0, 0.002, x.size)], axis=1)
    step, slope = step_slope(pts)
    assert np.nanmax(step) < 0.02
    assert np.degrees(np.nanmedian(slope)) < 1.0


def test_step_of_30cm_scores_near_zero():
    x, y = plane_grid(-5, 10, -3, 3)
    z = np.where(x >= 5.0, 0.3, 0.0)  # a 0.3 m curb at x = 5
    pts = np.stack([x, y, z], axis=1)
    step, slope = step_slope(pts, cell=0.2, neighbourhood=1, step_rule="block")
    edge = np.abs(x - 5.0) < 0.15
    np.testing.assert_allclose(step[edge], 0.3, atol=1e-9)
    far = np.abs(x - 5.0) > 1.0
    assert np.abs(step[far]).max() < 1e-9
    foot = (x < 3.0) & (np.abs(y) < 1.0)  # the footprint is on the flat part
    out = geometric_score(pts, foot, c_step=0.1, w_step=1.0, w_slope=0.0, step_rule="block")
    assert out["b_step"] == pytest.approx(0.0, abs=1e-9)
    assert out["t_geo"][edge].max() < 0.1
    assert out["t_geo"][far].min() > 0.999
    both = geometric_score(pts, foot, c_step=0.1, c_slope=0.15, w_step=0.5, w_slope=0.5, step_rule="block")
    assert both["t_geo"][edge].max() < 0.1


def test_point_step_is_the_points_height_above_its_blocks_lowest():
    """The paper's per-point step (Sec. III-A-2): at a 0.3 m curb the curb's points keep the
    step, the ground at its foot gets none (the grid-level ``block`` rule gives both 0.3)."""
    x, y = plane_grid(-5, 10, -3, 3)
    z = np.where(x >= 5.0, 0.3, 0.0)
    pts = np.stack([x, y, z], axis=1)
    step, slope = step_slope(pts, cell=0.2, neighbourhood=1, step_rule="point")
    block, slope_b = step_slope(pts, cell=0.2, neighbourhood=1, step_rule="block")
    top = (x >= 5.0) & (x < 5.15)   # on the curb, its block reaches the ground below
    foot = (x < 5.0) & (x > 4.85)   # the ground beside it
    np.testing.assert_allclose(step[top], 0.3, atol=1e-9)
    np.testing.assert_allclose(step[foot], 0.0, atol=1e-9)
    np.testing.assert_allclose(block[foot], 0.3, atol=1e-9)
    np.testing.assert_array_equal(slope, slope_b)  # the rule changes the step only
    assert step.min() >= 0.0 and np.all(step <= block + 1e-12)
    fp = (x < 3.0) & (np.abs(y) < 1.0)
    out = geometric_score(pts, fp, c_step=0.1, w_step=1.0, w_slope=0.0)  # default: point
    assert out["t_geo"][top].max() < 0.1 and out["t_geo"][foot].min() > 0.999
    with pytest.raises(ValueError, match="step_rule"):
        step_slope(pts, step_rule="cell")


def test_20_degree_ramp_slope():
    x, y = plane_grid(0, 10, -3, 3)
    z = np.tan(np.radians(20.0)) * x
    step, slope = step_slope(np.stack([x, y, z], axis=1))
    deg = np.degrees(slope)
    assert np.all(np.abs(deg - 20.0) < 1.0)
    # a ramp down to the left (along y) has the same slope
    _, slope_y = step_slope(np.stack([x, y, -np.tan(np.radians(20.0)) * y], axis=1))
    assert np.all(np.abs(np.degrees(slope_y) - 20.0) < 1.0)


def test_vertical_wall_slope_is_ninety_degrees():
    ys, zs = np.meshgrid(np.arange(-2, 2, 0.02), np.arange(0, 1, 0.02))
    rng = np.random.default_rng(1)
    wall = np.stack([5.0 + rng.uniform(0, 0.1, ys.size), ys.ravel(), zs.ravel()], axis=1)
    _, slope = step_slope(wall)
    assert np.degrees(np.nanmedian(slope)) > 80 and np.nanmax(slope) <= np.pi / 2 + 1e-12


def test_nan_beyond_range_sparse_and_nonfinite():
    x, y = plane_grid(0, 2, 0, 2)
    pts = np.stack([x, y, np.zeros_like(x)], axis=1)
    extra = np.array([[90.0, 0.0, 0.0], [30.0, 30.0, 0.0], [np.nan, 0.0, 0.0]])
    step, slope = step_slope(np.concatenate([pts, extra]), max_range=80.0, min_neighbours=3)
    assert np.isfinite(step[: len(pts)]).all()
    # out of range, a lone point (1 < 3 neighbours), a NaN point
    assert np.isnan(step[-3:]).all() and np.isnan(slope[-3:]).all()


def test_cell_block_neighbourhood_reach():
    # points in x-cells 0, 1 and 3 (cell 0.2 m): a block reaches k cells either side
    pts = np.array([[0.05, 0.05, 0.0], [0.25, 0.05, 1.0], [0.65, 0.05, 5.0]] * 3)
    step, _ = step_slope(pts, cell=0.2, neighbourhood=1, min_neighbours=1, step_rule="block")
    # cell 0 sees cells {-1,0,1} -> z in {0, 1}; cell 1 sees {0,1,2} -> misses cell 3 (z=5)
    assert step[0] == pytest.approx(1.0) and step[1] == pytest.approx(1.0)
    assert step[2] == pytest.approx(0.0)  # cell 3 only sees itself (cells 2, 4 empty)
    step2, _ = step_slope(pts, cell=0.2, neighbourhood=2, min_neighbours=1, step_rule="block")
    assert step2[1] == pytest.approx(5.0) and step2[0] == pytest.approx(1.0)


def test_geometric_baseline_percentile():
    v = np.array([0.0, 1.0, 2.0, 3.0, 4.0, np.nan, 100.0])
    inside = np.array([True, True, True, True, True, True, False])
    assert geometric_baseline(v, inside, 50.0) == pytest.approx(2.0)
    assert geometric_baseline(v, inside, 100.0) == pytest.approx(4.0)
    assert geometric_baseline(v, np.zeros(7, bool)) == 0.0


def test_t_geo_formula_nan_and_skip():
    step = np.array([0.0, 0.1, 0.3, np.nan])
    slope = np.array([0.0, 0.5, np.nan, 0.0])
    t = t_geo(step, slope, b_step=0.1, b_slope=0.2, c_step=0.1, c_slope=0.15, w_step=0.6, w_slope=0.4)
    assert t[0] == pytest.approx(1.0)
    assert t[1] == pytest.approx(0.6 + 0.4 * np.exp(-0.3 / 0.15))
    assert np.isnan(t[2]) and np.isnan(t[3])
    t1 = t_geo(step, slope, b_step=0.1, b_slope=0.2, c_step=0.1, c_slope=0.15, w_step=1.0, w_slope=0.0)
    assert t1[2] == pytest.approx(np.exp(-0.2 / 0.1)) and np.isnan(t1[3])
    t2 = t_geo(step, None, b_step=0.1, b_slope=0, c_step=0.1, c_slope=1, w_step=1.0, w_slope=0.0)
    np.testing.assert_array_equal(t1, t2)
