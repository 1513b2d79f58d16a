"""The map's step / slope baselines ``b_g`` rule by rule (``TraversabilityMap._baselines``,
``trav/deploy/mapping.py``): the ``ring`` rule's mirrored percentile ``2 q50 - q(100 - tau)``
of step and slope against a brute force over a rough patch whose ground is 5 m up (heights
are taken from the base's ground, not from the world's 0), the ring's height gate at its
boundary, the ``footprint`` rule with one cell, ``driven`` counting only driven-over cells,
``zero`` naming itself; and the geometric layer computed once per update, however often read.

Each cell holds one point at its centre, so the window statistics are computed here from the
cells' heights (``tests/rules/test_rules_map_geometry.py``'s brute force), not by the map.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.rules.test_rules_map_geometry import K, brute_force
from trav.deploy.mapping import TraversabilityMap

RES, SIZE, N, C = 0.1, 3.0, 30, 15  # 30 x 30 cells, the base in cell (15, 15)


def make(**kw) -> TraversabilityMap:
    m = TraversabilityMap(size=SIZE, resolution=RES, geo_window=0.5, **kw)
    assert m.k == K
    return m


def scan_cells(heights: dict[tuple[int, int], float], ground: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(points, pose): one point at the centre of each cell (C + di, C + dj) at world height
    ``ground + h``, seen by a LiDAR 1 m above a base at (0, 0, ground)."""
    pts = [[(dj + 0.5) * RES, (di + 0.5) * RES, h - 1.0, 0.0] for (di, dj), h in heights.items()]
    T = np.eye(4)
    T[2, 3] = ground + 1.0
    return np.asarray(pts, np.float32), T


def fuse(m: TraversabilityMap, heights, ground: float = 0.0) -> TraversabilityMap:
    pts, T = scan_cells(heights, ground)
    m.update_points(pts, T, lidar_height=1.0)
    return m


def window_slope(E: np.ndarray, valid: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Per ok cell, the slope (rad) of the least-squares plane through its window's observed
    cells (float64 lstsq, in metres)."""
    p = K // 2
    out = np.full(E.shape, np.nan)
    for i, j in np.argwhere(ok):
        ii, jj = np.mgrid[max(0, i - p): min(N, i + p + 1), max(0, j - p): min(N, j + p + 1)]
        sel = valid[ii, jj]
        A = np.c_[(jj[sel] - j) * RES, (ii[sel] - i) * RES, np.ones(sel.sum())]
        (a, b, _c), *_ = np.linalg.lstsq(A, E[ii[sel], jj[sel]], rcond=None)
        out[i, j] = np.arctan(np.hypot(a, b))
    return out


def rough_patch(seed: int = 0) -> dict[tuple[int, int], float]:
    """Cells within 1.6 m of the base with 10 % left out, heights a tilt plus bumps of up to
    0.45 m (some beyond the ring's 0.3 m gate), none within 2 mm of the gate."""
    rng = np.random.default_rng(seed)
    out = {}
    for di in range(-14, 15):
        for dj in range(-14, 15):
            if di * di + dj * dj > 256 or rng.random() < 0.1:
                continue
            h = 0.04 * dj * RES + 0.02 * di * RES + rng.choice([0.0, 0.0, 0.0, rng.uniform(0.05, 0.45)])
            if abs(abs(h) - 0.3) < 2e-3:
                h += 0.01
            out[(di, dj)] = h
    return out


@pytest.mark.parametrize("tau", [80.0, 65.0])
def test_ring_baseline_is_the_mirrored_percentile_of_the_rings_cells_above_the_base_ground(tau):
    ground = 5.0  # the whole patch 5 m up: E is height above the base's ground
    m = fuse(make(baseline="ring", ring_radius=1.25, ring_height=0.3, tau=tau), rough_patch(), ground)
    assert m.base_z == ground
    L = m.layers()
    valid = L["observed_count"] > 0
    E = np.where(valid, L["elevation"].astype(np.float64) - ground, 0.0)
    step, ok = brute_force(E, valid, m.min_window_cells, "window")
    slope = window_slope(E, valid, ok)
    rr = RES * (np.arange(N) - C)
    ring = (rr[:, None] ** 2 + rr[None, :] ** 2 <= 1.25 ** 2) & ok & (np.abs(E) <= 0.3)
    assert 150 < ring.sum() < ok.sum() - 100  # the gate and the radius both leave cells out
    q = [0.5, 1.0 - tau / 100.0]
    s50, s_lo = np.quantile(step[ring], q)
    g50, g_lo = np.quantile(slope[ring], q)
    assert s50 - s_lo > 0.01 and g50 - g_lo > 0.01  # a wrong mirror shows
    assert m.baseline_source == "ring"
    assert m.b_step == pytest.approx(2 * s50 - s_lo, abs=1e-5)
    assert m.b_slope == pytest.approx(2 * g50 - g_lo, abs=2e-4)


def block(height=lambda di, dj: 0.0, rows=range(-6, 7), cols=range(-6, 7)):
    return {(di, dj): height(di, dj) for di in rows for dj in cols}


def test_the_rings_height_gate_takes_a_cell_exactly_at_ring_height():
    """Cells exactly 0.3 m up (exact in float32 here) are inside the 0.3 m gate: with
    ``min_baseline_cells`` equal to the ring's cell count with them, the ring gives the
    baseline; without them there would be too few."""
    heights = block(lambda di, dj: 0.3 if dj >= 3 else 0.0)
    m = fuse(make(baseline="ring", ring_height=0.3), heights)
    L = m.layers()
    valid = L["observed_count"] > 0
    high = valid & (L["elevation"] == np.float32(0.3))
    assert high.sum() == 13 * 4  # the four columns dj = 3..6, each cell exactly 0.3
    _step, ok = brute_force(np.zeros((N, N)), valid, m.min_window_cells, "window")
    n_ring = int(ok.sum())
    assert (ok & high).sum() > 0
    m = fuse(make(baseline="ring", ring_height=0.3, min_baseline_cells=n_ring), heights)
    assert m.baseline_source == "ring"
    m = fuse(make(baseline="ring", ring_height=0.3, min_baseline_cells=n_ring + 1), heights)
    assert m.baseline_source == "none" and np.isnan(m.b_step)


def test_the_footprint_rule_takes_a_single_footprint_cell():
    """A flat block entirely outside the 0.5 m footprint (0.6 m and further) and one observed
    cell inside it, 0.4 m ahead, whose window reaches the block: one footprint cell has a
    step and slope, which is enough for the footprint rule."""
    heights = block(rows=range(-5, 6), cols=range(6, 15))
    heights[(0, 4)] = 0.0
    m = fuse(make(baseline="footprint", footprint_radius=0.5), heights)
    assert m.baseline_source == "footprint" and m.b_step == 0.0 and m.b_slope == pytest.approx(0.0, abs=1e-6)
    del heights[(0, 4)]
    m = fuse(make(baseline="footprint", footprint_radius=0.5), heights)
    assert m.baseline_source == "none"


def test_the_driven_rule_takes_only_driven_over_cells_within_driven_radius():
    """Flat ground with a 0.4 m kerb ring 0.75-0.95 m from the base: the driven-over cells
    (the 0.5 m footprint at the one pose) all have step 0, the rest of the 1 m disc does not,
    so the driven baseline is 0 with a 1 m ``driven_radius`` as with 0.5 m."""
    def h(di, dj):
        return 0.4 if 0.75 < np.hypot(di, dj) * RES <= 0.95 else 0.0

    heights = block(h, rows=range(-14, 15), cols=range(-14, 15))
    wide = fuse(make(baseline="driven", driven_radius=1.0, footprint_radius=0.5), heights)
    tight = fuse(make(baseline="driven", driven_radius=0.5, footprint_radius=0.5), heights)
    assert wide.baseline_source == tight.baseline_source == "driven"
    assert wide.b_step == tight.b_step == 0.0
    # the disc's other cells would give another baseline
    L = wide.layers()
    valid = L["observed_count"] > 0
    E = np.where(valid, L["elevation"].astype(np.float64), 0.0)
    step, ok = brute_force(E, valid, wide.min_window_cells, "window")
    rr = RES * (np.arange(N) - C)
    disc = (rr[:, None] ** 2 + rr[None, :] ** 2 <= 1.0) & ok
    assert np.quantile(step[disc], 0.8) > 0.3


def test_the_zero_rule_names_itself():
    m = fuse(make(baseline="zero"), block())
    assert (m.b_step, m.b_slope, m.baseline_source) == (0.0, 0.0, "zero")


def test_the_geometric_layer_is_computed_once_per_update_however_often_it_is_read(monkeypatch):
    calls = []
    orig = TraversabilityMap._update_geometric
    monkeypatch.setattr(TraversabilityMap, "_update_geometric", lambda self: calls.append(1) or orig(self))
    m = fuse(make(baseline="zero"), block())
    assert calls == []  # computed when read, not at the update
    first = m.layers()["geo_trav"]
    _ = m.layers(), m.tensors(), m.b_step, m.baseline_source  # more reads
    assert len(calls) == 1
    fuse(m, block(lambda di, dj: 0.2 if dj > 0 else 0.0))
    second = m.layers()["geo_trav"]
    _ = m.b_slope  # another read
    assert len(calls) == 2 and not np.array_equal(first, second, equal_nan=True)
    assert isinstance(m.tensors()["geo_trav"], torch.Tensor) and len(calls) == 2


def test_a_new_map_has_no_baseline_and_computes_nothing_until_a_scan():
    for rule in ("driven", "ring", "footprint", "zero"):
        m = make(baseline=rule)
        assert m.baseline_source == "none" and np.isnan(m.b_step) and np.isnan(m.b_slope)
        assert not np.isfinite(m.layers()["geo_trav"]).any()


def test_min_baseline_cells_of_one_takes_a_ring_of_one_cell():
    """The footprint case's one cell 0.4 m ahead is the only cell of a 0.45 m ring."""
    heights = block(rows=range(-5, 6), cols=range(6, 15))
    heights[(0, 4)] = 0.0
    m = fuse(make(baseline="ring", ring_radius=0.45, min_baseline_cells=1), heights)
    assert m.baseline_source == "ring" and m.b_step == 0.0


def test_on_an_odd_grid_the_discs_are_centred_on_the_base_cell():
    """n = 21: the centre cell is (10, 10), and a 0.12 m footprint is it and its four
    neighbours. One observed footprint cell, (9, 10), beside a block 0.3 m and more away."""
    m = TraversabilityMap(size=2.1, resolution=RES, geo_window=0.5, baseline="footprint",
                          footprint_radius=0.12)
    assert m.n == 21
    cells = [(i, j) for i in range(4, 8) for j in range(6, 15)] + [(9, 10)]
    pts = np.array([[-1.0 + (j + 0.5) * RES, -1.0 + (i + 0.5) * RES, -1.0, 0.0] for i, j in cells], np.float32)
    T = np.eye(4)
    T[2, 3] = 1.0
    m.update_points(pts, T, lidar_height=1.0)
    assert m.origin == pytest.approx((-1.0, -1.0))
    assert m.baseline_source == "footprint"
