"""The map's geometric layer, cell by cell against a brute force (``TraversabilityMap.
_update_geometric``, ``trav/deploy/mapping.py``): on a tilted plane observed with holes, every
cell whose k x k window holds enough non-collinear observed cells gets the plane's slope
exactly (a least-squares fit of a plane is exact on a plane, also in a window only partly
observed, where the offsets' means are far from 0), its step is max - min (``step=window``)
or its own height above the window's lowest (``step=cell``) over the observed cells, and
every other cell is unknown. Also what ``layers()`` returns besides the layers, the cell
centres, and the semantic layer as the mean of the points' probabilities.

Only one LiDAR point falls in each cell, so each cell's elevation is that point's height.
"""

from __future__ import annotations

import numpy as np
import pytest

from trav.deploy.mapping import TraversabilityMap
from trav.geometry.terrain import t_geo_unit

RES, SIZE, K = 0.1, 3.0, 5  # 30 x 30 cells, origin (-1.5, -1.5); geo_window 0.5 m -> k = 5
GX, GY = 0.15, -0.1  # the plane's gradient (world z = GX x + GY y)
LIDAR_Z, LIDAR_HEIGHT = 1.3, 1.0  # base 0.3 m above the world's z = 0


def plane_scan(seed: int = 0) -> np.ndarray:
    """(M, 4) LiDAR-frame points at the cell centres of [-1.4, 0.4] x [-1.4, 1.4], a quarter
    left out, and of one column at x = 1.25 (collinear: no fit), all on the plane."""
    gx, gy = np.arange(-1.4, 0.4, RES) + RES / 2, np.arange(-1.4, 1.4, RES) + RES / 2
    x, y = (a.ravel() for a in np.meshgrid(gx, gy))
    keep = np.random.default_rng(seed).random(x.size) > 0.25
    x, y = np.r_[x[keep], np.full(20, 1.25)], np.r_[y[keep], np.arange(20) * RES - 0.95]
    z = GX * x + GY * y - LIDAR_Z
    return np.stack([x, y, z, np.zeros_like(x)], 1).astype(np.float32)


def pose() -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = LIDAR_Z
    return T


def brute_force(E: np.ndarray, valid: np.ndarray, min_cells: int, step_rule: str):
    """(step, ok) per cell: the window's observed cells, their offsets' covariance
    determinant (cells^4) and the step rule, in float64."""
    n, p = E.shape[0], K // 2
    step, ok = np.full(E.shape, np.nan), np.zeros(E.shape, bool)
    for i in range(n):
        for j in range(n):
            if not valid[i, j]:
                continue
            ii, jj = np.mgrid[max(0, i - p): i + p + 1, max(0, j - p): j + p + 1]
            inside = (ii < n) & (jj < n)
            ii, jj = ii[inside], jj[inside]
            sel = valid[ii, jj]
            if sel.sum() < min_cells:
                continue
            dx, dy = (jj[sel] - j).astype(float), (ii[sel] - i).astype(float)
            cov = np.cov(np.stack([dx, dy]), bias=True)
            if np.linalg.det(cov) <= 1e-2:
                continue
            z = E[ii[sel], jj[sel]]
            ok[i, j] = True
            step[i, j] = z.max() - z.min() if step_rule == "window" else E[i, j] - z.min()
    return step, ok


SCORE = dict(c_step=0.3, c_slope=1.0)


@pytest.mark.parametrize("step_rule", ["window", "cell"])
def test_slope_is_the_planes_and_step_the_windows_in_every_cell_that_has_a_fit(step_rule):
    slope_only = TraversabilityMap(size=SIZE, resolution=RES, geo_window=0.5, baseline="zero",
                                   step=step_rule, w_step=0.0, w_slope=1.0, **SCORE)
    step_only = TraversabilityMap(size=SIZE, resolution=RES, geo_window=0.5, baseline="zero",
                                  step=step_rule, w_step=1.0, w_slope=0.0, **SCORE)
    for m in (slope_only, step_only):
        assert m.k == K
        m.update_points(plane_scan(), pose(), lidar_height=LIDAR_HEIGHT)
    L = slope_only.layers()
    valid = L["observed_count"] > 0
    E = np.where(valid, L["elevation"].astype(np.float64) - (LIDAR_Z - LIDAR_HEIGHT), 0.0)
    step, ok = brute_force(E, valid, slope_only.min_window_cells, step_rule)
    assert ok.sum() > 200 and (valid & ~ok).sum() >= 20  # partial windows and cells without a fit
    geo_slope, geo_step = L["geo_trav"], step_only.layers()["geo_trav"]
    np.testing.assert_array_equal(np.isfinite(geo_slope), ok)
    np.testing.assert_array_equal(np.isfinite(geo_step), ok)
    theta = np.arctan(np.hypot(GX, GY))
    want_slope = t_geo_unit(np.zeros(1), np.array([theta]), b_step=0.0, b_slope=0.0, w_step=0.0,
                            w_slope=1.0, **SCORE)[0]
    assert 0.05 < want_slope < 0.95  # not saturated: a wrong slope shows
    np.testing.assert_allclose(geo_slope[ok], want_slope, atol=2e-4)
    want_step = t_geo_unit(step[ok], np.zeros(ok.sum()), b_step=0.0, b_slope=0.0, w_step=1.0,
                           w_slope=0.0, **SCORE)
    np.testing.assert_allclose(geo_step[ok], want_step, atol=2e-4)


def test_layers_carry_the_origin_and_resolution_and_the_cell_centres_are_centres():
    m = TraversabilityMap(size=SIZE, resolution=RES)
    m.update_points(plane_scan(), pose(), lidar_height=LIDAR_HEIGHT)
    L = m.layers()
    assert L["origin"].dtype == np.float64 and L["origin"].tolist() == pytest.approx([-1.5, -1.5])
    assert float(L["resolution"]) == RES and L["resolution"].dtype == np.float64
    x, y = m.cell_centres()
    assert x.shape == y.shape == (30, 30)
    np.testing.assert_allclose(x[0, :3], [-1.45, -1.35, -1.25])
    np.testing.assert_allclose(y[:3, 0], [-1.45, -1.35, -1.25])
    # the point at a cell's centre lands in that cell
    pts = plane_scan()
    j = np.floor((pts[:, 0] + 1.5) / RES).astype(int)
    i = np.floor((pts[:, 1] + 1.5) / RES).astype(int)
    np.testing.assert_allclose(x[i, j], pts[:, 0], atol=1e-6)
    np.testing.assert_allclose(y[i, j], pts[:, 1], atol=1e-6)


def test_semantic_layer_is_the_mean_of_the_points_probabilities():
    m = TraversabilityMap(size=SIZE, resolution=RES, min_range=0.5)
    pts = np.array([[1.05, 0.05, -1.0, 0], [1.06, 0.06, -1.0, 0], [1.07, 0.04, -1.0, 0],
                    [-1.05, 0.05, -1.0, 0]], np.float32)  # three in one cell, one alone
    T = np.eye(4)
    T[2, 3] = 1.0
    m.update_points(pts, T, np.array([0.2, 0.6, 0.7, 0.9], np.float32), lidar_height=1.0)
    sem = m.layers()["sem_trav"]
    assert sem[15, 25] == pytest.approx(0.5, abs=1e-6)
    assert sem[15, 4] == pytest.approx(0.9, abs=1e-6)
    assert np.isfinite(sem).sum() == 2
