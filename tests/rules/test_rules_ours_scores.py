"""``ours_point_scores``: T_geo from ``geometric_score`` with every setting handed over,
divided by ``w_step + w_slope``; a zero total weight is refused."""

from __future__ import annotations

import numpy as np
import pytest

from trav.geometry.terrain import geometric_score
from trav.labelers.geometric import ours_point_scores


def _scan():
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-8, 8, 4000), rng.uniform(-8, 8, 4000), rng.normal(-1, 0.03, 4000)])
    pts[:300, 2] += rng.uniform(0.05, 0.5, 300)   # rubble: steps and slopes of all sizes
    fp = (np.abs(pts[:, 1]) < 0.8) & (pts[:, 0] > 0)
    return pts, fp


KW = dict(tau=60.0, c_step=0.07, c_slope=0.2, w_step=0.7, w_slope=0.2, cell=0.3, neighbourhood=2, max_range=6.0)


def test_every_setting_reaches_geometric_score_and_the_score_is_normalised():
    pts, fp = _scan()
    got = ours_point_scores(pts, fp, **KW)
    ref = geometric_score(pts, fp, **KW)
    np.testing.assert_array_equal(got["t_geo"], np.asarray(ref["t_geo"]) / (0.7 + 0.2))
    assert np.nanmax(got["t_geo"]) <= 1.0 + 1e-12
    base = ours_point_scores(pts, fp)
    for key, value in KW.items():  # each setting alone changes the scores on this scan
        one = ours_point_scores(pts, fp, **{key: value})
        assert not np.array_equal(one["t_geo"], base["t_geo"], equal_nan=True), key


def test_zero_total_weight_is_refused():
    pts, fp = _scan()
    with pytest.raises(ValueError, match=r"^w_step \+ w_slope must be > 0$"):
        ours_point_scores(pts, fp, w_step=0.0, w_slope=0.0)
