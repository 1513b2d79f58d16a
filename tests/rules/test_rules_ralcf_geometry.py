"""RALCF's LiDAR term (``ralcf_point_scores``) against values worked out by hand: the height
term's reference is the trajectory's ground at the point's horizontal range (interpolated
between future poses), the gradient term the step above the footprint's tau-percentile."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trav.geometry.terrain import step_slope
from trav.labelers.geometric import ralcf_point_scores

# future poses along x, climbing 0.1 m per metre; the current pose is the identity
FUT = np.tile(np.eye(4), (11, 1, 1))
FUT[:, 0, 3] = np.arange(11.0)
FUT[:, 2, 3] = 0.1 * np.arange(11.0)


def _cone(z0: float) -> np.ndarray:
    """Dense points on the surface z = 0.1 * hypot(x, y) + z0 (the trajectory's ground, seen by
    range), 0.1 m apart, ranges 1-9 m."""
    g = np.arange(-9.0, 9.0001, 0.1)
    x, y = np.meshgrid(g, g)
    r = np.hypot(x, y)
    keep = (r >= 1) & (r <= 9)
    return np.column_stack([x[keep], y[keep], 0.1 * r[keep] + z0])


# points lifted above the reference (or below it): along x, and beside the path (along y)
PROBES = [((5.0, 0.0), 0.05), ((5.0, 0.0), -0.2), ((0.0, 6.0), 0.1), ((-3.0, -4.0), 0.2)]


def _with_probes(z0: float):
    pts = _cone(z0)
    probes = np.array([[x, y, 0.1 * math.hypot(x, y) + z0 + dz] for (x, y), dz in PROBES])
    return np.vstack([pts, probes]), len(pts)


def _height(dz: float, std: float = 0.1) -> float:
    return math.exp(-dz * dz / std ** 2) if dz > 0 else 1.0


@pytest.mark.parametrize("height_std", [0.1, 0.3])
def test_height_term_is_relative_to_the_trajectorys_ground_at_the_same_range(height_std):
    pts, n = _with_probes(z0=-1.0)       # LiDAR 1 m above the ground: ground = pose z - h
    fp = np.zeros(len(pts), bool)
    # the gradient term is made 1 everywhere (a huge std) so that the score is 0.5 (height + 1)
    s = ralcf_point_scores(pts, fp, FUT, np.eye(4), h=1.0, height_std=height_std, gradient_std=1e9)
    for k, (_, dz) in enumerate(PROBES):
        assert s[n + k] == pytest.approx(0.5 * (_height(dz, height_std) + 1.0), abs=1e-9), PROBES[k]
    assert np.nanmin(s[:n]) == pytest.approx(1.0)  # on the reference surface: 1


def test_with_a_base_frame_the_reference_is_the_base_origins_and_h_is_unused():
    """T_base_lidar: the LiDAR 1 m above the base origin. The future base origins lie on
    z = 0.1 x in the current base frame, so the reference is z = 0.1 * range there."""
    T_bl = np.eye(4)
    T_bl[2, 3] = 1.0
    pts, n = _with_probes(z0=0.0)
    fp = np.zeros(len(pts), bool)
    s = ralcf_point_scores(pts, fp, FUT, np.eye(4), h=5.0, gradient_std=1e9, T_base_lidar=T_bl)
    for k, (_, dz) in enumerate(PROBES):
        assert s[n + k] == pytest.approx(0.5 * (_height(dz) + 1.0), abs=1e-9), PROBES[k]


@pytest.mark.parametrize("kw", [{}, {"tau": 50.0, "cell": 0.3, "neighbourhood": 2, "max_range": 7.0}])
def test_gradient_term_is_the_step_above_the_footprints_percentile(kw):
    pts, n = _with_probes(z0=-1.0)
    fp = (np.abs(pts[:, 1]) < 0.5) & (pts[:, 0] > 0)  # the strip ahead of the robot
    s = ralcf_point_scores(pts, fp, FUT, np.eye(4), h=1.0, height_std=1e9, gradient_std=0.05, **kw)
    step, _ = step_slope(pts, step_rule="block", **{k: v for k, v in kw.items() if k != "tau"})
    b = np.percentile(step[fp & np.isfinite(step)], kw.get("tau", 90.0))
    expected = 0.5 * (1.0 + np.exp(-np.maximum(0.0, step - b) ** 2 / 0.05 ** 2))
    np.testing.assert_allclose(s, expected, rtol=1e-12, equal_nan=True)
    assert (step[n:] > b).any() and b > 0  # the probes' steps are above the footprint's baseline
    if kw:
        assert np.isnan(s[np.hypot(pts[:, 0], pts[:, 1]) > 7.0]).all()
    # no footprint point: the baseline is 0, every step counts
    s0 = ralcf_point_scores(pts, np.zeros(len(pts), bool), FUT, np.eye(4), h=1.0, height_std=1e9,
                            gradient_std=0.05, **kw)
    np.testing.assert_allclose(s0, 0.5 * (1.0 + np.exp(-step ** 2 / 0.05 ** 2)), rtol=1e-12, equal_nan=True)
