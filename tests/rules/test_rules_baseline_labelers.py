"""The baseline labelers' own settings reach the functions they configure (EVAA's look-ahead is
its 3-second horizon whatever the robot's ``n_future``; its travel and footprint-size skips)."""

from __future__ import annotations

import pytest

from tests import labeler_scene as scene
from trav.labelers.base import SkipFrame
from trav.labelers.evaa import EvaaLabeler
from trav.stages.context import Footprint


def _evaa(n_future: int = 100, **kw) -> EvaaLabeler:
    fp = Footprint(sensor_height=1.0, radius=0.5, n_future=n_future)
    return EvaaLabeler(segmenter=scene.ColourSAM(), footprint=fp, **kw)


def test_evaa_horizon_is_three_seconds_not_the_robots_n_future():
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    res = _evaa(n_future=5).label(seq, seq[0])
    assert int(res.debug["horizon_poses"]) == 31  # t = 0 .. 3 s at 10 Hz, not the robot's 5 + 1
    short = _evaa(n_future=5, horizon_s=1.0).label(seq, seq[0])
    assert int(short.debug["horizon_poses"]) == 11


def test_evaa_max_poses_bounds_the_look_ahead():
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    assert int(_evaa(max_poses=25).label(seq, seq[0]).debug["horizon_poses"]) == 26


def test_evaa_min_travel_and_min_footprint_px_are_its_own():
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))  # 1 m/s: 3 m in the 3-s horizon
    _evaa(min_travel=2.5).label(seq, seq[0])
    with pytest.raises(SkipFrame, match="no future motion"):
        _evaa(min_travel=3.5).label(seq, seq[0])
    with pytest.raises(SkipFrame, match="footprint not in view"):
        _evaa(min_footprint_px=10**7).label(seq, seq[0])


@pytest.mark.parametrize("multimask", [True, False])
def test_evaa_prompts_sam_with_the_footprint_only_and_keeps_the_best_score(multimask):
    import numpy as np

    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    sam = scene.ColourSAM()
    fp = scene.footprint()
    res = EvaaLabeler(segmenter=sam, footprint=fp, multimask=multimask, num_prompts=7).label(seq, seq[0])
    assert sam.flags == [(multimask, 0)]  # one call, no negative prompts
    d = res.debug
    assert d["pos_prompts"].shape == (7, 2) and d["pos_prompts"].dtype == np.float32
    assert d["neg_prompts"].shape == (0, 2) and d["neg_prompts"].dtype == np.float32
    assert d["scores"].dtype == np.float32 and len(d["scores"]) == len(d["candidates"])
    assert int(d["chosen"]) == int(np.argmax(d["scores"]))
    np.testing.assert_array_equal(res.dense, d["candidates"][int(d["chosen"])].astype(np.uint8))
    assert d["footprint"][np.rint(d["pos_prompts"][:, 1]).astype(int), np.rint(d["pos_prompts"][:, 0]).astype(int)].all()


def _footprint_labeler(**kw):
    from trav.labelers.footprint import FootprintLabeler

    return FootprintLabeler(footprint=scene.footprint(), **kw)


def test_footprint_labeler_horizon_travel_and_size():
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    assert int(_footprint_labeler().label(seq, seq[0]).debug["horizon_poses"]) == 101   # n = 100 poses
    assert int(_footprint_labeler(horizon_s=2.0).label(seq, seq[0]).debug["horizon_poses"]) == 21
    _footprint_labeler(horizon_s=2.0, min_travel=1.5).label(seq, seq[0])
    with pytest.raises(SkipFrame, match="no future motion"):
        _footprint_labeler(horizon_s=2.0, min_travel=2.5).label(seq, seq[0])
    with pytest.raises(SkipFrame, match="footprint not in view"):
        _footprint_labeler(min_footprint_px=10**7).label(seq, seq[0])


@pytest.mark.parametrize("neg", [0, 255])
def test_footprint_labeler_values(neg):
    import numpy as np

    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    res = _footprint_labeler(negative_value=neg).label(seq, seq[0])
    fp = res.debug["footprint"]
    assert (res.dense[fp] == 1).all() and (res.dense[~fp] == neg).all() and res.dense.dtype == np.uint8


def test_footprint_labeler_refuses_other_negative_values():
    with pytest.raises(ValueError, match="negative_value must be 0 or 255, got 7"):
        _footprint_labeler(negative_value=7)


def test_evaa_default_k_is_the_conf_fallback_25():
    # conf/labeler/evaa.yaml: num_prompts: ${oc.select:dataset.labeling.num_prompts,25}
    assert _evaa().num_prompts == 25
