"""Each of the map's knobs that the defaults never move, seen to change the map
(``trav/deploy/mapping.py``): the height ramp (``max_height``, ``ramp_slope``, ``ramp_start``),
``min_window_cells``, and the baseline rules' ``driven_radius``, ``min_baseline_cells``,
``ring_radius`` and ``ring_height``; and ``TraversabilityMap``'s defaults are conf's.

The scans are a few points placed at cell centres by hand, the LiDAR 1 m above the base at the
world origin, so the expected answer of each case is counted or computed here: which points
the ramp keeps, which cells a window has enough observed neighbours for, and which rule's cell
count reaches ``min_baseline_cells``.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import yaml

from tests.rules.test_rules_defaults import CONF, _literal
from trav.deploy.mapping import TraversabilityMap

RES = 0.1
SIZE = 4.0  # 40 x 40 cells, origin (-2, -2): cell (i, j) holds world x = -2 + 0.1 j + 0.05, ...


def centre(j: int) -> float:
    """World coordinate of the centre of cell index ``j`` along either axis."""
    return -SIZE / 2 + RES * j + RES / 2


def scan(world_xyz) -> np.ndarray:
    """World points (the base at the origin, z up) as the LiDAR 1 m above it sees them."""
    p = np.asarray(world_xyz, dtype=np.float32).reshape(-1, 3)
    return np.concatenate([p - np.float32([0, 0, 1]), np.zeros((len(p), 1), np.float32)], 1)


def fuse(world_xyz, **kw) -> TraversabilityMap:
    m = TraversabilityMap(size=SIZE, resolution=RES, **kw)
    T = np.eye(4)
    T[2, 3] = 1.0
    m.update_points(scan(world_xyz), T, lidar_height=1.0)
    return m


def observed(m: TraversabilityMap, x: float, y: float) -> bool:
    i, j = int(np.floor((y + SIZE / 2) / RES)), int(np.floor((x + SIZE / 2) / RES))
    return bool(m.layers()["observed_count"][i, j] > 0)


# -- the height ramp: a point is dropped above max_height + ramp_slope * max(0, d - ramp_start)

def ramp_points():
    # d = 0.85 m (inside ramp_start) at 1.45 / 1.55 m; d = 1.55 m at 1.60 / 1.70 m
    return [(0.85, 0.05, 1.45), (0.85, 0.45, 1.55), (1.55, 0.05, 1.60), (1.55, 0.45, 1.70)]


def kept(m) -> list[bool]:
    return [observed(m, x, y) for x, y, _ in ramp_points()]


def test_default_ramp_keeps_what_its_formula_keeps():
    # d(1.55, 0.05) = 1.5508, ceiling 1.5 + 0.3 * 0.5508 = 1.665; d(1.55, 0.45) = 1.614, 1.684
    assert kept(fuse(ramp_points())) == [True, False, True, False]


@pytest.mark.parametrize("kw, want", [
    (dict(max_height=1.6), [True, True, True, True]),          # 1.55 < 1.6; 1.70 <= 1.6 + 0.18
    (dict(max_height=1.4), [False, False, False, False]),      # 1.45 > 1.4; 1.60 > 1.4 + 0.165
    (dict(ramp_slope=0.0), [True, False, False, False]),       # no ramp: 1.60 > 1.5
    (dict(ramp_slope=0.4), [True, False, True, True]),         # 1.70 <= 1.5 + 0.4 * 0.614
    (dict(ramp_start=1.4), [True, False, False, False]),       # ceiling 1.5 + 0.3 * 0.15: 1.60 > 1.545
    (dict(ramp_start=0.5), [True, True, True, True]),          # 1.55 <= 1.5 + 0.3 * 0.46
    (dict(ramp_start=0.0), [True, True, True, True]),          # 1.55 <= 1.5 + 0.3 * 0.85
])
def test_each_ramp_knob_moves_the_ceiling(kw, want):
    assert kept(fuse(ramp_points(), **kw)) == want


# -- min_window_cells: fewer observed cells in the k x k window give no geometric value

def square(j0: int, i0: int, n: int, z: float = 0.0) -> list[tuple[float, float, float]]:
    return [(centre(j), centre(i), z) for i in range(i0, i0 + n) for j in range(j0, j0 + n)]


@pytest.mark.parametrize("min_cells, finite", [(1, 4), (4, 4), (5, 0)])
def test_min_window_cells_on_a_two_by_two_patch(min_cells, finite):
    # 4 observed cells, all in each other's 11 x 11 window, not collinear (det 0.0625 cells^4)
    m = fuse(square(30, 30, 2), baseline="zero", min_window_cells=min_cells)
    geo = m.layers()["geo_trav"]
    assert int(np.isfinite(geo).sum()) == finite
    if finite:
        assert np.allclose(geo[np.isfinite(geo)], 1.0)  # flat: step 0, slope 0


# -- the baseline rules' cell counts

def test_driven_needs_min_baseline_cells_driven_cells_near_the_base():
    # a 5 x 5 flat patch on cells 18..22 (corners -0.2 .. 0.2 m from the base): all under the
    # footprint (0.5 m), all within driven_radius (1 m), all in the ring (6 m, |E| <= 0.3)
    patch = square(18, 18, 5)
    assert fuse(patch, min_baseline_cells=25).baseline_source == "driven"
    # 26 driven cells are not there, and the ring's 25 cells are too few as well
    assert fuse(patch, min_baseline_cells=26).baseline_source == "none"


def test_driven_radius_decides_which_cells_count_as_driven():
    patch = square(18, 18, 5)
    # within 0.12 m of the base (cell corners): cells (20, 20) and its four neighbours (0.1 m;
    # the diagonal ones are 0.141 m away): 5 < 25,
    # so the ring rule, with the same 25 cells, gives the baseline
    assert fuse(patch, min_baseline_cells=25, driven_radius=0.12).baseline_source == "ring"
    assert fuse(patch, min_baseline_cells=5, driven_radius=0.12).baseline_source == "driven"
    assert fuse(patch, min_baseline_cells=6, driven_radius=0.12).baseline_source == "ring"


def far_patch(z: float):
    # 5 x 5 cells 1.25 .. 1.65 m ahead of the base (corners 1.2 .. 1.6 m), none driven over
    return square(32, 18, 5, z)


def test_ring_radius_decides_which_cells_are_the_ring():
    kw = dict(baseline="ring", min_baseline_cells=25)
    assert fuse(far_patch(0.0), **kw, ring_radius=2.0).baseline_source == "ring"
    # corners at sqrt(1.2^2 + 0.2^2) = 1.217 .. 1.612 m: a 1.4 m ring holds only some of them
    assert fuse(far_patch(0.0), **kw, ring_radius=1.4).baseline_source == "none"
    assert fuse(far_patch(0.0), **kw, ring_radius=1.0).baseline_source == "none"
    assert fuse(far_patch(0.0), baseline="ring", min_baseline_cells=26, ring_radius=2.0).baseline_source == "none"


def test_ring_height_gates_the_ring_around_the_bases_ground():
    kw = dict(baseline="ring", min_baseline_cells=25, ring_radius=2.0)
    assert fuse(far_patch(0.35), **kw).baseline_source == "none"  # 0.35 m above: not ground
    assert fuse(far_patch(0.35), **kw, ring_height=0.4).baseline_source == "ring"
    assert fuse(far_patch(-0.35), **kw).baseline_source == "none"  # below, too (|E|)
    assert fuse(far_patch(-0.35), **kw, ring_height=0.4).baseline_source == "ring"


def skewed(pts):
    """Heights 0.0004 k^2 (k = 0..24): a skewed spread, where 2 q50 - q20 and q80 differ."""
    return [(x, y, 0.0004 * k * k) for k, (x, y, _) in enumerate(pts)]


# step="cell" on a 5 x 5 patch: every cell's 11 x 11 window holds the whole patch, so a cell's
# step is its height above the patch's lowest, 0.0004 k^2. Linear-interpolated percentiles over
# k = 0..24: q50 = k 12 = 0.0576, q20 = k 4.8 = 0.0064 + 0.8 * 0.0036 = 0.00928,
# q80 = k 19.2 = 0.1444 + 0.2 * 0.0156 = 0.14752.
Q50, Q20, Q80 = 0.0576, 0.00928, 0.14752


def test_ring_baseline_is_the_mirrored_percentile():
    m = fuse(skewed(far_patch(0.0)), baseline="ring", min_baseline_cells=25, ring_radius=2.0, step="cell")
    assert m.baseline_source == "ring"
    assert m.b_step == pytest.approx(2 * Q50 - Q20, abs=1e-5)  # 0.10592, not q80's 0.14752


def test_driven_and_footprint_baselines_are_the_plain_percentile():
    for baseline in ("driven", "footprint"):
        m = fuse(skewed(square(18, 18, 5)), baseline=baseline, min_baseline_cells=25, step="cell")
        assert m.baseline_source == baseline
        assert m.b_step == pytest.approx(Q80, abs=1e-5)
    m = fuse(skewed(square(18, 18, 5)), min_baseline_cells=25, step="cell", tau=50.0)
    assert m.b_step == pytest.approx(Q50, abs=1e-5)


# -- the constructor's defaults are conf/config.yaml's map.grid

def test_map_defaults_are_confs():
    grid = yaml.safe_load((CONF / "config.yaml").read_text())["map"]["grid"]
    params = inspect.signature(TraversabilityMap).parameters
    checked = 0
    for name, p in params.items():
        if name not in grid or p.default is inspect.Parameter.empty:
            continue
        raw = _literal(grid[name])  # an oc.select entry: the fallback it gives without a dataset
        assert raw == p.default, f"map.grid.{name}: conf {raw!r}, TraversabilityMap {p.default!r}"
        checked += 1
    assert checked >= 20
    m = TraversabilityMap()  # and the object built with them holds them
    assert (m.resolution, m.n, m.k, m.tau, m.baseline, m.w_geo, m.step) == (0.1, 300, 11, 80.0, "driven", 0.5, "window")
