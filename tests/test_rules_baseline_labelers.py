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
