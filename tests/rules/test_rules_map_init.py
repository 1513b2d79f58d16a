"""What ``TraversabilityMap()`` holds when built with its defaults, read against conf's
``map.grid`` (``trav/deploy/mapping.py``): every number and mask the constructor derives, so a
default that drifts from conf is seen in the object a user's code builds, not only in the
signature; and the constructor's checks at their exact bounds, word for word.

The footprint, driven and ring masks are recomputed here in float32, as the map computes its
cell distances, so the cells at exactly the radius (0.5 m is 5 cells) count as inside.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
import yaml

from tests.rules.test_rules_defaults import CONF, _literal
from trav.deploy.mapping import TraversabilityMap

GRID = {k: _literal(v) for k, v in yaml.safe_load((CONF / "config.yaml").read_text())["map"]["grid"].items()}


def disc(n: int, res: float, radius: float) -> np.ndarray:
    rr = (np.arange(n) - n // 2).astype(np.float32) * np.float32(res)
    d2 = rr[:, None] ** 2 + rr[None, :] ** 2
    return d2 <= np.float32(radius ** 2)


def test_the_default_map_holds_confs_numbers():
    m = TraversabilityMap()
    g = GRID
    assert m.device == torch.device("cpu")
    assert (m.resolution, m.n) == (g["resolution"], round(g["size"] / g["resolution"]))
    assert (m.noise_factor, m.gate, m.outlier_variance) == (g["noise_factor"], g["mahalanobis_thresh"],
                                                           g["outlier_variance"])
    assert (m.min_range, m.max_height, m.ramp_slope, m.ramp_start) == (g["min_range"], g["max_height"],
                                                                       g["ramp_slope"], g["ramp_start"])
    assert m.k == round(g["geo_window"] / g["resolution"]) | 1 == 11
    assert m.min_window_cells == g["min_window_cells"] and m.step == g["step"]
    assert m.score == {k: float(g[k]) for k in ("c_step", "c_slope", "w_step", "w_slope")}
    assert (m.tau, m.baseline, m.w_geo) == (g["tau"], g["baseline"], g["w_geo"])
    assert (m.min_baseline_cells, m.ring_height) == (g["min_baseline_cells"], g["ring_height"])
    n = m.n
    np.testing.assert_array_equal(m._footprint.numpy(), disc(n, m.resolution, g["footprint_radius"]))
    np.testing.assert_array_equal(m._near.numpy(), disc(n, m.resolution, g["driven_radius"]))
    np.testing.assert_array_equal(m._ring.numpy(), disc(n, m.resolution, g["ring_radius"]))
    assert int(m._footprint.sum()) == 81  # 0.5 m at 0.1 m: the cells at exactly 5 cells count


def test_the_default_maps_state_is_empty_and_its_buffers_are_sized():
    m = TraversabilityMap(size=2.0)
    assert m._state.shape == (6, 20, 20) and not m._state.any()
    assert m._acc.shape == (4, 20 * 20 + 1)
    assert m._geo.shape == (20, 20) and torch.isnan(m._geo).all()
    assert m._fp_box == (slice(5, 16), slice(5, 16)) and m._footprint_patch.shape == (11, 11)
    assert (m.recentres, m.updates, m.base_z, m._ix0) == (0, 0, 0.0, None)


def test_the_smallest_window_is_three_cells():
    assert TraversabilityMap(size=2.0, geo_window=0.1).k == 3  # 1 cell asked: 3, odd
    assert TraversabilityMap(size=2.0, geo_window=0.4).k == 5  # 4 cells: the next odd


def test_a_footprint_below_one_cell_is_the_centre_cell_and_its_neighbours_within_a_cell():
    m = TraversabilityMap(size=2.0, footprint_radius=0.01)
    np.testing.assert_array_equal(m._footprint.numpy(), disc(20, 0.1, 0.1))


@pytest.mark.parametrize("kw", [dict(size=1.5, resolution=0.5), dict(size=0.31, resolution=0.1),
                                dict(size=0.3, resolution=0.1), dict(size=0.6, resolution=0.2),
                                dict(size=0.26, resolution=0.1)])
def test_three_cells_are_enough(kw):
    # the grid has round(size / resolution) cells; 0.3 / 0.1 is 2.9999999999999996 and
    # 3 x 0.1 > 0.3 in floats, which a "size < 3 x resolution" check refused
    assert TraversabilityMap(**kw).n == 3


@pytest.mark.parametrize("size, resolution", [(0.24, 0.1), (0.2, 0.1), (30.0, 0.0), (30.0, -0.1), (0.5, -0.1)])
def test_a_grid_under_three_cells_or_a_resolution_not_above_zero_is_refused(size, resolution):
    with pytest.raises(ValueError) as e:
        TraversabilityMap(size=size, resolution=resolution)
    assert str(e.value) == (f"map: need resolution > 0 and size >= 3 cells, got size={size}, "
                            f"resolution={resolution}")


@pytest.mark.parametrize("w_geo", [0.0, 1.0])
def test_w_geo_takes_both_ends(w_geo):
    assert TraversabilityMap(size=2.0, w_geo=w_geo).w_geo == w_geo


@pytest.mark.parametrize("w_geo", [-0.01, 1.01, 2.0])
def test_w_geo_outside_zero_one_is_refused(w_geo):
    with pytest.raises(ValueError) as e:
        TraversabilityMap(size=2.0, w_geo=w_geo)
    assert str(e.value) == f"map.w_geo must be in [0, 1], got {w_geo}"
