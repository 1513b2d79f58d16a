"""T_geo on the unit scale (:func:`trav.geometry.terrain.t_geo_unit`, what the map and the
labelers' thresholds read), worked out by hand: ``(w_step e_step + w_slope e_slope) /
(w_step + w_slope)`` with ``e = exp(-max(0, x - b) / c)``."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from trav.geometry.terrain import t_geo_unit


def test_t_geo_unit_by_hand_with_unequal_weights():
    """step 0.3 m over b_step 0.1 with c_step 0.1: e = exp(-2); slope 0.2 rad under b_slope 0.25:
    e = 1; weights 2 and 1: (2 exp(-2) + 1) / 3."""
    got = t_geo_unit(np.array([0.3]), np.array([0.2]), b_step=0.1, b_slope=0.25, c_step=0.1,
                     c_slope=0.15, w_step=2.0, w_slope=1.0)
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, [(2 * math.exp(-2.0) + 1.0) / 3.0], rtol=1e-12)


def test_t_geo_unit_step_only_ignores_the_slope_and_reaches_1():
    """w_slope = 0 (KITTI-360 / campus): the slope is not needed and a flat step scores 1, not
    w_step."""
    got = t_geo_unit(np.array([0.0, 0.2]), None, b_step=0.0, b_slope=0.0, c_step=0.1, c_slope=0.15,
                     w_step=0.5, w_slope=0.0)
    np.testing.assert_allclose(got, [1.0, math.exp(-2.0)], rtol=1e-12)


def test_t_geo_unit_is_the_same_for_any_scale_of_the_weights():
    step, slope = np.array([0.05, 0.4]), np.array([0.3, 0.0])
    kw = {"b_step": 0.0, "b_slope": 0.1, "c_step": 0.1, "c_slope": 0.15}
    a = t_geo_unit(step, slope, w_step=0.5, w_slope=0.5, **kw)
    b = t_geo_unit(step, slope, w_step=3.0, w_slope=3.0, **kw)
    np.testing.assert_allclose(a, b, rtol=1e-12)
    want = 0.5 * np.exp(-step / 0.1) + 0.5 * np.exp(-np.maximum(0, slope - 0.1) / 0.15)
    np.testing.assert_allclose(a, want, rtol=1e-12)


def test_t_geo_unit_keeps_a_tensor_a_tensor():
    got = t_geo_unit(torch.tensor([0.2], dtype=torch.float32), torch.tensor([0.0]), b_step=0.0,
                     b_slope=0.0, c_step=0.1, c_slope=0.15, w_step=1.0, w_slope=1.0)
    assert isinstance(got, torch.Tensor) and got.dtype == torch.float32
    np.testing.assert_allclose(got.numpy(), [(math.exp(-2.0) + 1.0) / 2.0], rtol=1e-6)


@pytest.mark.parametrize("w", [(0.0, 0.0), (0.5, -0.5), (-1.0, 0.0)])
def test_t_geo_unit_refuses_weights_that_do_not_sum_above_0(w):
    with pytest.raises(ValueError, match=r"^w_step \+ w_slope must be > 0$"):
        t_geo_unit(np.array([0.0]), np.array([0.0]), b_step=0.0, b_slope=0.0, c_step=0.1,
                   c_slope=0.15, w_step=w[0], w_slope=w[1])
