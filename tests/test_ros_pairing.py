"""trav.ros.pairing without ROS: newest-first pairing with drops counted, unpairable stamps,
a bounded queue, and odometry interpolated as the offline Sequence interpolates it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from trav.data import Sequence, Trajectory
from trav.ros.pairing import OdomBuffer, PairQueue


def test_the_newest_pair_is_taken_and_older_images_count_as_dropped():
    q = PairQueue(tolerance=0.05, keep=10)
    for t in (1.0, 1.1, 1.2):
        q.add("image", t, f"img{t}")
        q.add("scan", t + 0.01, f"scan{t}")
    (img, scan), problems = q.take()
    assert (img.msg, scan.msg) == ("img1.2", "scan1.2") and not problems
    assert q.dropped == 2 and q.pairs == 1
    assert q.take() == (None, [])  # nothing left: the older ones went with the drop


def test_an_image_waits_for_its_scan_and_no_pair_is_dropped_in_order():
    q = PairQueue(tolerance=0.05)
    q.add("image", 2.0, "a")
    assert q.take() == (None, [])  # its scan may still come
    q.add("scan", 2.03, "b")
    (img, scan), _ = q.take()
    assert (img.msg, scan.msg) == ("a", "b") and q.dropped == 0


def test_a_stamp_the_other_stream_has_passed_is_unpaired():
    q = PairQueue(tolerance=0.05)
    q.add("image", 5.0, "lonely")
    q.add("scan", 6.0, "late scan")
    pair, problems = q.take()
    assert pair is None and q.unpaired == 1
    assert (problems[0].key, problems[0].stamp) == ("image", 5.0)
    assert problems[0].nearest == pytest.approx(1.0)
    q.add("image", 6.01, "its image")
    (img, scan), _ = q.take()
    assert (img.msg, scan.msg) == ("its image", "late scan")


def test_the_queue_is_bounded_and_what_falls_off_is_counted():
    q = PairQueue(tolerance=0.05, keep=3)
    for k in range(10):
        q.add("image", float(k), k)
    assert len(q) == 3 and q.dropped == 7
    q.add("image", 0.5, "late")  # out of order: sorted in, then the oldest falls off
    assert len(q) == 3 and q.dropped == 8


def _trajectory(n: int = 30) -> Trajectory:
    t = np.arange(n) * 0.1
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.from_euler("z", 0.3 * t[:, None]).as_matrix()
    poses[:, :3, 3] = np.stack([t, np.sin(t), 0.1 * t], 1)
    return Trajectory(t, poses)


def test_odometry_is_interpolated_as_the_offline_sequence_does():
    traj = _trajectory()
    buf = OdomBuffer(history=10.0)
    for t, T in zip(traj.times, traj.poses, strict=True):
        buf.add(t, T)
    stamps = np.array([0.0, 0.05, 0.5, 1.234, 2.9])
    seq = Sequence("s", None, [str(i) for i in range(len(stamps))], stamps, traj, loader=lambda i: None)
    for k, t in enumerate(stamps):
        pose, status = buf.pose_at(float(t))
        assert status == "ok"
        np.testing.assert_allclose(pose, seq.poses[k], atol=1e-12)


def test_a_stamp_outside_the_odometry_is_never_given_a_pose():
    buf = OdomBuffer(history=1.0)
    assert buf.pose_at(0.0) == (None, "later")  # none yet
    for t, T in zip(*(_trajectory().times, _trajectory().poses), strict=True):
        buf.add(t, T)
    assert buf.pose_at(5.0) == (None, "later")
    assert buf.pose_at(0.5) == (None, "earlier")  # older than the history kept (1 s behind 2.9)
    assert buf.wait_pose(5.0, timeout=0.05) == (None, "later")
    buf.add(2.9, np.eye(4))  # not newer than the last: ignored
    assert buf.out_of_order == 1


def test_a_clock_that_jumps_back_restarts_the_odometry():
    buf = OdomBuffer(history=10.0, jump=1.0)
    for t in (10.0, 10.1, 10.2):
        buf.add(t, np.eye(4))
    buf.add(10.15, np.eye(4))  # a little late: ignored
    assert buf.out_of_order == 1 and buf.restarts == 0
    buf.add(0.0, np.eye(4))  # the bag started over
    buf.add(0.1, np.eye(4))
    assert buf.restarts == 1 and buf.times == [0.0, 0.1]
    assert buf.pose_at(0.05)[1] == "ok"
