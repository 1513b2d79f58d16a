"""``dataset.footprint.horizon_s`` means the same look-ahead for inspect and every labeler
(issue 11, item 10): one function picks the future trajectory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trav.datasets.folder import FolderDataset
from trav.labelers.base import SkipFrame
from trav.labelers.common import future_trajectory
from trav.registry import LABELERS
from trav.stages.context import Footprint


def _labeler(name: str, fp: Footprint):
    # the backends are never reached: the horizon leaves no future motion, so the frame skips
    backends = {"ours": {"segmenter": None, "features": None}, "ralcf": {"features": None}}.get(name, {})
    return LABELERS.get(name)(footprint=fp, **backends)


@pytest.mark.parametrize("name", ["ours", "ralcf", "footprint"])
def test_labelers_honour_the_footprint_horizon(folder_drive: Path, name: str):
    (seq,) = FolderDataset(root=str(folder_drive), sequences=["s0"]).sequences()
    frame = seq[0]
    # 10 Hz poses at 1 m/s: within 0.3 s the robot moves 0.3 m < min_travel 0.5 m
    with pytest.raises(SkipFrame, match="no future motion"):
        _labeler(name, Footprint(1.0, 0.5, 100, horizon_s=0.3)).label(seq, frame)


def test_one_future_for_inspect_and_labelers(folder_drive: Path):
    (seq,) = FolderDataset(root=str(folder_drive), sequences=["s0"]).sequences()
    fp = Footprint(1.0, 0.5, 100, horizon_s=2.0)
    traj = future_trajectory(seq, seq[1], fp)
    inspect_poses = seq.future_poses(1, fp.n_future, fp.horizon_s)  # what inspect draws
    np.testing.assert_array_equal(traj.poses, inspect_poses)
    assert len(traj.poses) == 21  # the frame's pose + 2 s of 10 Hz poses
    np.testing.assert_allclose(traj.times, 0.5 + np.arange(21) * 0.1, atol=1e-9)
    # an explicit horizon (EVAA's 3 s, footprint's own) overrides the robot's
    assert len(future_trajectory(seq, seq[1], fp, horizon_s=1.0).poses) == 11
    assert len(future_trajectory(seq, seq[1], fp, n=5, horizon_s=None).poses) == 6
