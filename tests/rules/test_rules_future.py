"""``future_trajectory``'s skips, each with its exact reason (the label store records it, and
``trav inspect`` counts frames by it): a frame loaded without a pose, a drive without poses,
a frame outside the trajectory's time span ("no pose"), and a frame at the drive's last pose
or one standing still ("no future motion")."""

from __future__ import annotations

import numpy as np
import pytest

from trav.data import Trajectory
from trav.labelers.base import SkipFrame


def _skip(seq, frame) -> str:
    from tests import labeler_scene as scene
    from trav.labelers.common import future_trajectory

    with pytest.raises(SkipFrame) as e:
        future_trajectory(seq, frame, scene.footprint())
    return str(e.value)


def test_no_pose_in_each_of_its_three_ways():
    from tests import labeler_scene as scene

    seq, _ = scene.sequence()
    frame = seq[0]
    frame.pose = None  # the drive has poses, this frame was loaded without one
    assert _skip(seq, frame) == "no pose"
    seq, _ = scene.sequence(no_poses=True)
    assert _skip(seq, seq[0]) == "no pose"
    tr = scene.trajectory()
    seq, _ = scene.sequence(traj=Trajectory(tr.times + 5.0, tr.poses))  # starts 5 s after the frame
    assert not seq.pose_valid[0]
    assert _skip(seq, seq[0]) == "no pose"


def test_no_future_motion_at_the_last_pose_and_standing_still():
    from tests import labeler_scene as scene

    tr = scene.trajectory()
    seq, _ = scene.sequence(traj=Trajectory(tr.times - tr.times[-1], tr.poses))  # ends at the frame
    assert seq.future(0, 100)[0].shape == (1, 4, 4)
    assert _skip(seq, seq[0]) == "no future motion"
    still = Trajectory(tr.times, np.tile(np.eye(4), (len(tr.times), 1, 1)))
    seq, _ = scene.sequence(traj=still)
    assert _skip(seq, seq[0]) == "no future motion"


def test_footprint_polygons_are_16_gons_by_default():
    from trav.geometry.footprint import footprint_polygons

    polys = footprint_polygons(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), 0.5)
    assert [len(p) for p in polys] == [16, 16, 4]  # two discs and the quad between them
