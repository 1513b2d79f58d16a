"""The traversability elevation map, its costmap and the synthetic BEV ground truth, on small
scans the tests make."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from trav.deploy.costmap import FREE, OCCUPIED, UNKNOWN, read_costmap, write_costmap
from trav.deploy.mapping import LAYERS, TraversabilityMap
from trav.geometry.terrain import t_geo, t_geo_unit

RES = 0.1


def grid_scan(z_of_xy, lo=-6.0, hi=6.0, step=RES) -> np.ndarray:
    """Points at the cell centres of a RES grid (so every cell holds one point), LiDAR frame."""
    g = np.arange(lo, hi, step) + step / 2
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    return np.stack([x, y, z_of_xy(x, y), np.zeros_like(x)], 1).astype(np.float32)


def pose(x=0.0, y=0.0, z=1.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def at(m: TraversabilityMap, layers: dict, name: str, x: float, y: float) -> float:
    j = int(np.floor((x - m.origin[0]) / RES))
    i = int(np.floor((y - m.origin[1]) / RES))
    return float(layers[name][i, j])


def box_world(x, y):
    return np.where((np.abs(x - 3.0) < 0.5) & (np.abs(y) < 0.5), -0.5, -1.0)


def test_flat_ground_and_box_layers():
    pts = grid_scan(box_world)
    prob = np.where(box_world(pts[:, 0], pts[:, 1]) > -0.9, 0.1, 0.9).astype(np.float32)
    prob[np.abs(pts[:, 1]) > 4] = np.nan  # "out of the camera's view": no semantic value there
    m = TraversabilityMap(size=10.0, resolution=RES, w_geo=0.5, c_step=0.1, w_step=1.0, w_slope=0.0)
    m.update_points(pts, pose(), prob, lidar_height=1.0)
    L = m.layers()
    assert set(LAYERS) <= set(L) and L["trav"].shape == (100, 100) and L["trav"].dtype == np.float32
    assert at(m, L, "elevation", 1.55, 0.05) == pytest.approx(0.0, abs=1e-5)  # ground: -1 + pose z 1
    assert at(m, L, "elevation", 3.05, 0.05) == pytest.approx(0.5, abs=1e-5)  # box top
    assert at(m, L, "geo_trav", 1.55, 1.55) == pytest.approx(1.0)  # flat ground
    assert at(m, L, "geo_trav", 2.55, 0.05) == pytest.approx(np.exp(-0.5 / 0.1), abs=1e-4)  # box edge: 0.5 m step
    assert at(m, L, "sem_trav", 1.55, 1.55) == pytest.approx(0.9)
    assert at(m, L, "trav", 2.55, 0.05) == pytest.approx(0.5 * np.exp(-5.0) + 0.5 * 0.1, abs=1e-4)
    # only geometry where the camera never looked: the fused layer is the geometric one
    assert np.isnan(at(m, L, "sem_trav", 1.55, 4.55))
    assert at(m, L, "trav", 1.55, 4.55) == pytest.approx(at(m, L, "geo_trav", 1.55, 4.55))
    assert L["observed_count"].max() == 1 and np.isnan(L["elevation"][L["observed_count"] == 0]).all()


def test_nan_points_dropped_and_near_and_high_points_filtered():
    pts = grid_scan(lambda x, y: np.full_like(x, -1.0), -4, 4)
    m1 = TraversabilityMap(size=10.0)
    m1.update_points(pts, pose(), lidar_height=1.0)
    noisy = np.concatenate([pts, np.full((50, 4), np.nan, np.float32),
                            [[0.2, 0.1, 0.0, 0.0]],     # 0.22 m from the sensor: the robot's own body
                            [[2.0, 2.0, 3.0, 0.0]]]).astype(np.float32)  # 4 m above the ground: a crown
    m2 = TraversabilityMap(size=10.0)
    m2.update_points(noisy, pose(), lidar_height=1.0)
    for k in LAYERS:
        np.testing.assert_array_equal(m1.layers()[k], m2.layers()[k])


def test_kalman_fusion_and_outlier_gate():
    m = TraversabilityMap(size=10.0, noise_factor=0.05, mahalanobis_thresh=2.0, outlier_variance=0.01)
    cell = np.array([[2.05, 0.05, -1.0, 0.0]], np.float32)
    m.update_points(cell, pose(), lidar_height=1.0)
    v1 = 0.05 * float((cell[0, :3] ** 2).sum())
    L = m.layers()
    assert at(m, L, "variance", 2.05, 0.05) == pytest.approx(v1, rel=1e-4)
    m.update_points(cell + [0, 0, 0.2, 0], pose(), lidar_height=1.0)  # within the gate: fused
    v2 = 0.05 * float(((cell[0, :3] + [0, 0, 0.2]) ** 2).sum())
    L = m.layers()
    assert at(m, L, "elevation", 2.05, 0.05) == pytest.approx((0.0 * v2 + 0.2 * v1) / (v1 + v2), abs=1e-5)
    v12 = v1 * v2 / (v1 + v2)
    assert at(m, L, "variance", 2.05, 0.05) == pytest.approx(v12, rel=1e-4)
    h = at(m, L, "elevation", 2.05, 0.05)
    m.update_points(cell + [0, 0, 1.4, 0], pose(), lidar_height=1.0)  # 1.3 m off: gated out
    L = m.layers()
    assert at(m, L, "elevation", 2.05, 0.05) == pytest.approx(h)
    assert at(m, L, "variance", 2.05, 0.05) == pytest.approx(v12 + 0.01, rel=1e-4)
    assert at(m, L, "observed_count", 2.05, 0.05) == 3


def test_grid_moves_with_the_pose_and_recentres_on_a_jump():
    m = TraversabilityMap(size=10.0)
    m.update_points(grid_scan(box_world, -4, 4), pose(), lidar_height=1.0)
    assert m.origin == pytest.approx((-5.0, -5.0))
    before = at(m, m.layers(), "elevation", 3.05, 0.05)
    state = m._state
    empty = np.zeros((0, 4), np.float32)
    m.update_points(empty, pose(1.23, -0.51), lidar_height=1.0)
    assert m._state is state  # shifted in place, not re-allocated
    assert m.origin == pytest.approx((-3.8, -5.6))
    L = m.layers()
    assert at(m, L, "elevation", 3.05, 0.05) == pytest.approx(before)  # world-fixed content stays put
    assert np.isnan(at(m, L, "elevation", 6.15, 0.05))  # newly entered cells are unknown
    assert m.recentres == 0
    m.update_points(empty, pose(40.0), lidar_height=1.0)  # further than the grid: start over
    assert m.recentres == 1 and not (m.layers()["observed_count"] > 0).any()


def test_geometric_layer_computed_when_read_is_the_layer_of_the_last_update():
    """The geometric layer is computed at the first read after an update (scans fused between
    two reads of the map cost nothing there): whatever the read pattern, a read gives the layer
    the current state defines, and a box entering the map after a read shows up in the next one."""
    rough = lambda x, y: -1.0 + 0.02 * np.sin(7 * x) * np.cos(5 * y)  # noqa: E731
    every, once = TraversabilityMap(size=12.0), TraversabilityMap(size=12.0)
    for k in range(6):
        T = pose(0.3 * k)
        for m in (every, once):
            m.update_points(grid_scan(rough, -5, 5), T, lidar_height=1.0)
        every.layers()  # read after every scan (the other map is read once, at the end)
    assert np.isfinite(every.b_step)
    A, B = every.layers(), once.layers()
    every._update_geometric()  # from scratch, on the same state
    C = every.layers()
    for name in ("geo_trav", "trav"):
        assert np.array_equal(A[name], B[name], equal_nan=True)
        assert np.array_equal(A[name], C[name], equal_nan=True)
    assert (every.b_step, every.baseline_source) == (once.b_step, once.baseline_source)
    every.update_points(grid_scan(lambda x, y: np.maximum(rough(x, y), box_world(x - 1.0, y)), -5, 5),
                        pose(4.0), lidar_height=1.0)  # a box at world x = 7.5..8.5
    L = every.layers()
    assert at(every, L, "geo_trav", 7.6, 0.05) < 0.5 < at(every, L, "geo_trav", 5.0, 0.05)


def test_grid_centred_on_the_base_frame():
    T_base_lidar = np.eye(4)
    T_base_lidar[:3, 3] = (2.0, 0.0, 1.0)  # LiDAR 2 m ahead of the base, 1 m up
    m = TraversabilityMap(size=10.0)
    m.update_points(grid_scan(box_world, -4, 4), pose(), T_base_lidar=T_base_lidar)
    assert m.origin == pytest.approx((-7.0, -5.0))  # base at world x = -2
    assert m.base_z == pytest.approx(0.0)


def test_slope_on_a_plane_scored_with_the_labelers_t_geo():
    theta = 0.2
    m = TraversabilityMap(size=10.0, geo_window=0.5, baseline="zero", c_step=0.1, c_slope=0.15,
                          w_step=0.5, w_slope=0.5)
    m.update_points(grid_scan(lambda x, y: np.tan(theta) * x - 1.0, -4, 4), pose(), lidar_height=1.0)
    L = m.layers()
    step = np.tan(theta) * 4 * RES  # max - min over a 5-cell window of a plane along x
    want = float(t_geo_unit(np.array([step]), np.array([theta]), b_step=0.0, b_slope=0.0, c_step=0.1,
                            c_slope=0.15, w_step=0.5, w_slope=0.5)[0])
    assert at(m, L, "geo_trav", 1.55, -0.95) == pytest.approx(want, abs=1e-4)


def test_footprint_baseline_like_the_labeler():
    theta = 0.2  # the robot stands on this slope: its own slope and step are the baseline
    m = TraversabilityMap(size=10.0, baseline="footprint", tau=80, footprint_radius=0.5)
    m.update_points(grid_scan(lambda x, y: np.tan(theta) * x - 1.0, -4, 4), pose(), lidar_height=1.0)
    assert m.b_slope == pytest.approx(theta, abs=1e-3)
    assert at(m, m.layers(), "geo_trav", 1.55, -0.95) == pytest.approx(1.0, abs=1e-3)


def test_t_geo_same_numbers_for_numpy_and_torch():
    step = np.array([0.0, 0.05, 0.3, np.nan])
    slope = np.array([0.0, 0.3, 0.1, 0.2])
    kw = dict(b_step=0.02, b_slope=0.05, c_step=0.1, c_slope=0.15, w_step=0.5, w_slope=0.5)
    a = t_geo(step, slope, **kw)
    b = t_geo(torch.tensor(step), torch.tensor(slope), **kw)
    assert isinstance(b, torch.Tensor)
    np.testing.assert_allclose(b.numpy(), a, rtol=1e-12)
    np.testing.assert_allclose(t_geo_unit(step, slope, **kw), a)  # weights sum to 1


def test_mismatched_point_prob_is_a_clear_error():
    m = TraversabilityMap(size=10.0)
    with pytest.raises(ValueError, match="aligned with frame.points"):
        m.update_points(grid_scan(box_world, -2, 2), pose(), np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="rotation"):
        m.update_points(grid_scan(box_world, -2, 2), np.diag([2.0, 1, 1, 1]))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu():
    pts = grid_scan(box_world)
    prob = np.full(len(pts), 0.7, np.float32)
    a, b = TraversabilityMap(size=10.0), TraversabilityMap(size=10.0, device="cuda")
    for m in (a, b):
        m.update_points(pts, pose(), prob, lidar_height=1.0)
    for k in LAYERS:
        np.testing.assert_allclose(a.layers()[k], b.layers()[k], atol=1e-4)


def test_costmap_roundtrip_in_map_server_terms(tmp_path):
    trav = np.full((4, 6), np.nan, np.float32)
    trav[0, 0] = 0.9  # bottom-left cell (lowest y): free
    trav[3, 5] = 0.1  # top-right: occupied
    pgm, yml = write_costmap(tmp_path, trav, origin=(-1.5, 2.0), resolution=0.25, threshold=0.5)
    assert pgm.read_bytes()[:2] == b"P5"  # binary PGM, what map_server reads
    meta = read_costmap(yml)
    assert {k: meta[k] for k in ("image", "mode", "resolution", "origin", "negate")} == {
        "image": "costmap.pgm", "mode": "trinary", "resolution": 0.25, "origin": [-1.5, 2.0, 0.0], "negate": 0}
    occ = meta["occupancy"]
    assert occ[0, 0] == 0 and occ[3, 5] == 100 and (occ == -1).sum() == 22
    import cv2

    img = cv2.imread(str(pgm), cv2.IMREAD_UNCHANGED)
    assert img[3, 0] == FREE and img[0, 5] == OCCUPIED and img[1, 1] == UNKNOWN  # image row 0 = top


def test_bev_ground_truth_from_the_scene():
    from trav.datasets.classes import ClassMap
    from trav.datasets.synthetic.bev_gt import bev_ground_truth
    from trav.datasets.synthetic.textures import CLASS_NAMES, CLS
    from trav.datasets.synthetic.world import World

    R, C, cell = 40, 60, 0.1
    cls = np.full((R, C), CLS["grass"], np.uint8)
    cls[:, 40:] = CLS["rock"]
    z = np.zeros((R, C), np.float32)
    w = World("offroad", 0.0, 0.0, cell, z, z.copy(), cls, np.zeros((R, C), np.uint8))
    w.add_cylinders([(1.0, 2.0, 0.25, 0.0, 3.0, CLS["tree"], 0)])
    w.add_spheres([(3.0, 2.0, 3.0, 0.5, CLS["tree"], 0),   # high crown: drive under it
                   (1.0, 0.5, 0.8, 0.4, CLS["bush"], 0)])  # low: an obstacle
    w.finalize()
    cmap = ClassMap(CLASS_NAMES, ["grass"], ["sky", "void"])
    gt = bev_ground_truth(w, cmap, origin=(-0.5, -0.5), resolution=0.1, shape=(50, 70))

    def g(x, y):
        return gt[int((y + 0.5) / 0.1), int((x + 0.5) / 0.1)]

    assert g(0.52, 3.0) == 1 and g(5.02, 1.0) == 0  # grass / rock
    assert g(1.02, 2.02) == 0 and g(3.02, 2.02) == 1  # trunk / under a high crown
    assert g(1.02, 0.52) == 0  # low bush crown
    assert g(-0.3, 1.0) == 255 and g(6.4, 1.0) == 255  # outside the world


def test_window_reductions_match_brute_force():
    from trav.deploy.windows import window_max, window_moments

    rng = np.random.default_rng(1)
    n, k, p = 12, 5, 2
    v = torch.tensor((rng.random((n, n)) > 0.3).astype(np.float32))
    e = torch.tensor(rng.random((n, n)).astype(np.float32)) * v
    S = [s.numpy() for s in window_moments(v, e, k)]
    mx = window_max(e[None], k)[0].numpy()
    vv, ee = v.numpy(), e.numpy()
    for i, j in ((5, 7), (0, 0), (11, 3)):  # inside and at the borders (zero / -inf outside)
        ref, top = np.zeros(9), -np.inf
        for di in range(-p, p + 1):
            for dj in range(-p, p + 1):
                if 0 <= i + di < n and 0 <= j + dj < n:
                    a, z = vv[i + di, j + dj], ee[i + di, j + dj]
                    ref += [a, a * dj, a * di, z, a * dj * dj, a * dj * di, a * di * di, z * dj, z * di]
                    top = max(top, z)
        np.testing.assert_allclose([s[i, j] for s in S], ref, atol=1e-5)
        assert mx[i, j] == pytest.approx(top)
