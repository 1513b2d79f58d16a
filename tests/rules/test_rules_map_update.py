"""The map's scan update point by point (``TraversabilityMap.update_points`` / ``update``,
``trav/deploy/mapping.py``): which points a scan keeps (range, the height ramp measured from
the base, the grid's four edges), each cell's Kalman update at its gate, the per-point
variance ``noise_factor * range^2``, and what the update accepts (a torch scan of any float
dtype with extra columns, float64 probabilities, a base transform in any float dtype).

Every case is a few points placed by hand, with values exact in float32 where a rule is
probed at its boundary (a point at exactly ``min_range``, a height exactly at the ceiling,
a measurement exactly at the gate), so each expected map is worked out here, not by the map.
The grid is 2 m at 0.1 m with the base at the world origin: origin (-1, -1), cell column
``j`` holds world x in [-1 + 0.1 j, -0.9 + 0.1 j).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from trav.deploy.mapping import TraversabilityMap

RES, SIZE, N = 0.1, 2.0, 20


def lidar_pose(x: float = 0.0, y: float = 0.0, z: float = 1.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def grid(**kw) -> TraversabilityMap:
    """The 2 m test grid at 0.1 m, with the given knobs."""
    return TraversabilityMap(size=SIZE, resolution=RES, **kw)


def cells(m: TraversabilityMap) -> set[tuple[int, int]]:
    """The observed (row, column) cells."""
    return {tuple(int(v) for v in ij) for ij in np.argwhere(m.layers()["observed_count"] > 0)}


def fuse(points_lidar, T=None, **kw) -> TraversabilityMap:
    m = TraversabilityMap(size=kw.pop("size", SIZE), resolution=RES, **kw)
    p = np.asarray(points_lidar, np.float32).reshape(-1, 3)
    m.update_points(np.c_[p, np.zeros(len(p), np.float32)], lidar_pose() if T is None else T,
                    lidar_height=1.0)
    return m


# -- which points a scan keeps ----------------------------------------------------------------

def test_a_point_at_exactly_min_range_is_kept_and_one_inside_it_dropped():
    # LiDAR-frame range 0.5 = min_range (range^2 0.25, exact in float32): kept
    assert cells(fuse([[0.5, 0.0, 0.0]], min_range=0.5)) == {(10, 15)}
    # inside min_range (range^2 0.16 < 0.25, 0.5625 < 0.64): dropped, also where range^2
    # exceeds min_range^3 (0.125, 0.512)
    assert cells(fuse([[0.4, 0.0, 0.0]], min_range=0.5)) == set()
    assert cells(fuse([[0.75, 0.0, 0.0]], min_range=0.8)) == set()


def test_a_point_exactly_at_the_ceiling_is_kept_and_the_ceiling_is_above_the_base():
    # the LiDAR 1 m above the base: a point 0.5 m above the LiDAR is 1.5 m (= max_height)
    # above the base, 0.6 m away (inside ramp_start): exactly at the ceiling, kept
    assert cells(fuse([[0.6, 0.0, 0.5]], max_height=1.5, ramp_start=1.0)) == {(10, 16)}
    assert cells(fuse([[0.6, 0.0, 0.625]], max_height=1.5, ramp_start=1.0)) == set()
    # the base 2 m up (the LiDAR at 3 m): a point 1.2 m above the base is kept, its world
    # height (3.2 m) is not what the ceiling is compared with
    m = fuse([[0.6, 0.0, 0.2]], T=lidar_pose(z=3.0))
    assert m.base_z == 2.0 and cells(m) == {(10, 16)}


def test_the_ramp_is_measured_from_the_base_not_the_grid_origin():
    """Points at cell centres around a base at (0.7, -0.4, 0.2), at heights within 5 cm either
    side of the ceiling ``max_height + ramp_slope * max(0, d - ramp_start)``, d from the base:
    the kept ones are those a float64 reference keeps (the base's x and y both matter)."""
    rng = np.random.default_rng(3)
    bx, by, bz = 0.7, -0.4, 0.2
    m = TraversabilityMap(size=8.0, resolution=RES, max_height=1.0, ramp_slope=0.3, ramp_start=1.0)
    m.update_points(np.zeros((0, 4), np.float32), lidar_pose(bx, by, bz + 1.0), lidar_height=1.0)
    ox, oy = m.origin
    j, i = rng.integers(10, 70, 300), rng.integers(10, 70, 300)
    x, y = ox + (j + 0.5) * RES, oy + (i + 0.5) * RES
    d = np.hypot(x - bx, y - by)
    ceiling = 1.0 + 0.3 * np.maximum(0.0, d - 1.0)
    z = bz + ceiling + rng.choice([-1, 1], 300) * rng.uniform(0.01, 0.05, 300)
    pts = np.stack([x - bx, y - by, z - (bz + 1.0), np.zeros_like(x)], 1).astype(np.float32)
    keep = (z - bz <= ceiling) & ((pts[:, :3].astype(np.float64) ** 2).sum(1) >= 0.25)  # min_range 0.5
    m.update_points(pts, lidar_pose(bx, by, bz + 1.0), lidar_height=1.0)
    assert m.origin == (ox, oy) and 100 < keep.sum() < 250
    want = {(int(a), int(b)) for a, b, k in zip(i, j, keep, strict=True) if k}
    assert cells(m) == want


def test_the_grids_first_and_last_rows_and_columns_are_in_and_one_beyond_is_out():
    # LiDAR frame = world frame shifted 1 m up; column 0 is x in [-1, -0.9), row 0 likewise
    pts = [[-0.95, 0.05, -1.0], [0.05, -0.95, -1.0], [0.95, 0.05, -1.0], [0.05, 0.95, -1.0]]
    assert cells(fuse(pts)) == {(10, 0), (0, 10), (10, 19), (19, 10)}
    # one column past either side (x = 1.05 is column 20 = n, which would be row 11's column 0
    # if it were binned) and one row past either side
    out = [[1.05, 0.05, -1.0], [-1.05, 0.05, -1.0], [0.05, 1.05, -1.0], [0.05, -1.05, -1.0]]
    m = fuse(out)
    assert cells(m) == set() and m.layers()["observed_count"].sum() == 0


def test_without_a_base_transform_or_lidar_height_the_base_is_the_lidar():
    m = grid()
    m.update_points(np.array([[0.6, 0.0, -1.0, 0.0]], np.float32), lidar_pose(z=1.7))
    assert m.base_z == 1.7
    m.update_points(np.array([[0.6, 0.0, -1.0, 0.0]], np.float32), lidar_pose(z=1.7), lidar_height=0.5)
    assert m.base_z == pytest.approx(1.2)


# -- each cell's measurement and its Kalman update ----------------------------------------------

def measure(m: TraversabilityMap, z: float) -> tuple[float, float]:
    """One point 0.95 m ahead of a LiDAR at height ``z`` (range^2 0.9025), the base at the
    LiDAR (``lidar_height`` 0): the measured height is ``z``. Returns cell (10, 19)'s
    elevation and variance."""
    m.update_points(np.array([[0.95, 0.0, 0.0, 0.0]], np.float32), lidar_pose(z=z), lidar_height=0.0)
    L = m.layers()
    return float(L["elevation"][10, 19]), float(L["variance"][10, 19])


def test_the_variance_of_a_measurement_is_noise_factor_times_range_squared():
    # a point nearer than 1 m keeps its own range^2 (the clamp at min_range^2 only guards a
    # division by 0: it changes no kept point)
    h, v = measure(grid(noise_factor=0.05, min_range=0.5), 0.0)
    assert h == 0.0 and v == pytest.approx(0.05 * 0.95 ** 2, rel=1e-6)
    m = grid(noise_factor=0.05, min_range=0.5)
    m.update_points(np.array([[0.5, 0.0, 0.0, 0.0]], np.float32), lidar_pose(), lidar_height=1.0)
    assert float(m.layers()["variance"][10, 15]) == pytest.approx(0.05 * 0.25, rel=1e-6)
    # min_range above 1 m: a point at 2.5 m (range^2 6.25, between 2^2 and 2^3)
    m = TraversabilityMap(size=8.0, resolution=RES, noise_factor=0.05, min_range=2.0)
    m.update_points(np.array([[2.5, 0.0, 0.0, 0.0]], np.float32), lidar_pose(), lidar_height=1.0)
    var = m.layers()["variance"]
    assert float(var[np.isfinite(var)][0]) == pytest.approx(0.05 * 6.25, rel=1e-6)


V = 0.5 * 0.95 ** 2  # each measurement's variance with noise_factor 0.5
# the gate: 2 sigma of the cell's and the measurement's variances together, 2 sqrt(2 V) = 1.9 m


def test_a_measurement_inside_the_gate_is_fused_and_one_beyond_it_is_an_outlier():
    m = grid(noise_factor=0.5, mahalanobis_thresh=2.0, outlier_variance=0.01)
    assert measure(m, 0.0) == (0.0, pytest.approx(V))
    h, v = measure(m, 1.0)  # 1 m from the cell: fused, the mean, half the variance
    assert h == pytest.approx(0.5, abs=1e-6) and v == pytest.approx(V / 2)
    m = grid(noise_factor=0.5, mahalanobis_thresh=2.0, outlier_variance=0.01)
    measure(m, 0.0)
    h, v = measure(m, 2.0)  # beyond the gate: the cell keeps its height, its variance grows
    assert h == 0.0 and v == pytest.approx(V + 0.01)


def test_the_gate_compares_the_difference_of_heights_not_their_sum():
    m = grid(noise_factor=0.5, mahalanobis_thresh=2.0)
    measure(m, 1.0)
    h, v = measure(m, 1.5)  # 0.5 apart (their sum, 2.5, is beyond the 1.9 m gate)
    assert h == pytest.approx(1.25, abs=1e-6) and v == pytest.approx(V / 2)


def test_a_measurement_exactly_at_the_gate_is_fused():
    """range^2 = 1 and noise 0.5 make both variances 0.5 and the gate 2 sqrt(1) = 2 m, all
    exact in float32: a measurement 2 m from the cell's height is fused (``<=``)."""
    m = TraversabilityMap(size=4.0, resolution=RES, noise_factor=0.5, mahalanobis_thresh=2.0,
                          outlier_variance=0.01)
    pt = np.array([[1.0, 0.0, 0.0, 0.0]], np.float32)
    m.update_points(pt, lidar_pose(z=0.0), lidar_height=0.0)
    m.update_points(pt, lidar_pose(z=2.0), lidar_height=0.0)
    L = m.layers()
    assert L["observed_count"][20, 30] == 2
    assert float(L["elevation"][20, 30]) == 1.0 and float(L["variance"][20, 30]) == 0.25


# -- what update_points accepts -------------------------------------------------------------------

def scene() -> np.ndarray:
    rng = np.random.default_rng(0)
    p = np.c_[rng.uniform(-0.9, 0.9, (200, 2)), rng.uniform(-1.2, -0.8, 200), rng.uniform(0, 50, 200)]
    return p.astype(np.float32)


def same_map(a: TraversabilityMap, b: TraversabilityMap) -> None:
    La, Lb = a.layers(), b.layers()
    for k in ("elevation", "variance", "observed_count", "sem_trav"):
        np.testing.assert_array_equal(La[k], Lb[k], err_msg=k)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32, torch.bfloat16])
def test_a_torch_scan_of_any_float_dtype_with_an_intensity_column_is_the_numpy_scan(dtype):
    pts = scene()
    t = torch.from_numpy(pts).to(dtype)
    ref, m = grid(), grid()
    ref.update_points(t.float().numpy(), lidar_pose(), lidar_height=1.0)  # the same values
    m.update_points(t, lidar_pose(), lidar_height=1.0)  # intensity 0..50: not part of the range
    same_map(ref, m)
    assert ref.layers()["observed_count"].sum() > 100


def test_float64_point_probabilities_are_taken():
    pts, prob = scene(), np.random.default_rng(1).random(200)  # float64, numpy's default
    ref, m = grid(), grid()
    ref.update_points(pts, lidar_pose(), prob.astype(np.float32), lidar_height=1.0)
    m.update_points(pts, lidar_pose(), prob, lidar_height=1.0)
    same_map(ref, m)
    assert np.isfinite(m.layers()["sem_trav"]).sum() > 100


def test_a_base_transform_in_any_float_dtype_is_taken():
    T_bl = np.eye(4)
    T_bl[2, 3] = 1.0  # the LiDAR 1 m above the base: representable in float16
    ref, m = grid(), grid()
    ref.update_points(scene(), lidar_pose(), T_base_lidar=T_bl)
    m.update_points(scene(), lidar_pose().astype(np.float32), T_base_lidar=T_bl.astype(np.float16))
    same_map(ref, m)
    assert m.base_z == 0.0


def test_a_pose_that_is_not_rigid_is_named():
    T = lidar_pose()
    T[:3, :3] *= 1.1
    with pytest.raises(ValueError) as e:
        grid().update_points(scene(), T)
    assert str(e.value).startswith("T_world_lidar (frame pose) rotation is not a rotation")


# -- update(frame, prediction): the frame's own calibration and the prediction's probabilities ----

def frame(pose, T_base_lidar=None, lidar_height=None, key="000042"):
    calib = SimpleNamespace(T_base_lidar=T_base_lidar, lidar_height=lidar_height)
    return SimpleNamespace(key=key, pose=pose, points=scene(), calib=calib)


def test_update_fuses_the_frame_with_its_calibration_and_the_predictions_probabilities():
    prob = np.random.default_rng(2).random(200).astype(np.float32)
    T_bl = np.eye(4)
    T_bl[:3, 3] = (0.2, -0.1, 0.9)
    for kw in (dict(T_base_lidar=T_bl), dict(lidar_height=0.8)):
        ref, m = grid(), grid()
        ref.update_points(scene(), lidar_pose(0.3, 0.2, 1.0), prob, **kw)
        m.update(frame(lidar_pose(0.3, 0.2, 1.0), **kw), SimpleNamespace(point_prob=prob))
        same_map(ref, m)
        assert ref.base_z == m.base_z and ref.origin == m.origin
    # without a prediction: geometry only
    ref, m = grid(), grid()
    ref.update_points(scene(), lidar_pose(), lidar_height=1.0)
    m.update(frame(lidar_pose(), lidar_height=1.0))
    same_map(ref, m)
    assert not np.isfinite(m.layers()["sem_trav"]).any()


def test_update_refuses_a_frame_without_a_pose_naming_it():
    with pytest.raises(ValueError, match=r"^frame 000042 has no pose: the map needs T_world_lidar \(poses.txt\)$"):
        grid().update(frame(None))


# -- the semantic layer: the mean of the kept points' finite probabilities, over every scan ------

def test_the_semantic_layer_averages_finite_probabilities_of_kept_points_over_scans():
    # three points in cell (10, 15): probabilities 0.2, NaN (no pixel) and 0.6; a fourth point
    # with probability 0.9 is dropped (above the ceiling) but lies over the same cell
    pts = np.array([[0.51, 0.01, 0, 0], [0.52, 0.02, 0, 0], [0.53, 0.03, 0, 0], [0.54, 0.04, 1.0, 0]],
                   np.float32)
    m = grid(max_height=1.5)
    m.update_points(pts, lidar_pose(), np.array([0.2, np.nan, 0.6, 0.9], np.float32), lidar_height=1.0)
    sem = m.layers()["sem_trav"]
    assert cells(m) == {(10, 15)} and float(sem[10, 15]) == pytest.approx(0.4)
    # a second scan adds to the same cell's mean: (0.2 + 0.6 + 0.1) / 3
    m.update_points(pts[:1], lidar_pose(), np.array([0.1], np.float32), lidar_height=1.0)
    assert float(m.layers()["sem_trav"][10, 15]) == pytest.approx(0.3)
    assert m.updates == 2
    # a torch tensor of probabilities of any float dtype
    t = grid(max_height=1.5)
    t.update_points(pts, lidar_pose(), torch.tensor([0.25, float("nan"), 0.5, 0.9], dtype=torch.bfloat16),
                    lidar_height=1.0)
    assert float(t.layers()["sem_trav"][10, 15]) == pytest.approx(0.375)


def test_probabilities_not_aligned_with_the_scan_are_refused_in_trav_s_words():
    with pytest.raises(ValueError, match=r"^point_prob has 3 rows but the scan 200: "
                                         r"Prediction\.point_prob must be aligned with frame\.points$"):
        grid().update_points(scene(), lidar_pose(), np.zeros(3))
