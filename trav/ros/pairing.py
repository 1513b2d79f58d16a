"""Newest-first pairing of the camera and LiDAR streams, and the odometry at a scan's stamp.

Pure Python and numpy (no rclpy): the node's subscriber callbacks only :meth:`PairQueue.add`
and :meth:`OdomBuffer.add`; its worker thread takes the newest pair with
:meth:`PairQueue.take` and asks :meth:`OdomBuffer.pose_at` for the pose. Stamps are float64
seconds on the sensors' clock (``header.stamp``).

Drop rule: the worker always processes the newest image that has a scan within the tolerance;
every older image not yet processed is dropped and counted (:attr:`PairQueue.dropped`), and
each stream keeps at most ``keep`` messages, so a slow worker never builds a growing queue.
"""

from __future__ import annotations

import bisect
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from trav.data import Trajectory


@dataclass
class Stamped:
    """One received message: its ``header.stamp`` (s), the message, and when it arrived
    (``time.monotonic()``, for the latency report)."""

    stamp: float
    msg: Any
    arrival: float = 0.0


@dataclass
class Problem:
    """Why a message was skipped: ``key`` (``"image"``, ``"scan"``), the message's stamp, and
    the distance to the nearest stamp of the other stream (s; ``inf`` when it has none)."""

    key: str
    stamp: float
    nearest: float


class PairQueue:
    """Image and scan messages by stamp; :meth:`take` returns the newest pair.

    Args:
        tolerance: the largest ``|image stamp - scan stamp|`` of a pair (s).
        keep: messages kept per stream (the oldest fall off, unprocessed images counted as
            dropped).

    Counters: ``dropped`` (images never processed because a newer pair was, or that fell off
    the queue), ``unpaired`` (messages that can never have a partner: the other stream has
    moved past them by more than the tolerance; ``unpaired_by[key]`` per stream), ``pairs``
    (pairs handed out), ``received[key]`` (messages added per stream: what the subscription
    got from the middleware, to tell a message lost on the way from one the node discarded).
    Thread-safe: the callbacks add, one worker takes.
    """

    def __init__(self, tolerance: float, keep: int = 4):
        if tolerance < 0 or keep < 1:
            raise ValueError(f"need tolerance >= 0 and keep >= 1, got {tolerance}, {keep}")
        self.tolerance, self.keep = float(tolerance), int(keep)
        self._streams: dict[str, list[Stamped]] = {"image": [], "scan": []}
        self.cond = threading.Condition()
        self.dropped = self.unpaired = self.pairs = 0
        self.received = {"image": 0, "scan": 0}
        self.unpaired_by = {"image": 0, "scan": 0}

    def add(self, key: str, stamp: float, msg: Any) -> None:
        """Store a message of stream ``key`` (``"image"`` or ``"scan"``), kept sorted by stamp."""
        item = Stamped(float(stamp), msg, time.monotonic())
        with self.cond:
            q = self._streams[key]
            self.received[key] += 1
            q.insert(bisect.bisect_right([s.stamp for s in q], item.stamp), item)
            while len(q) > self.keep:
                q.pop(0)
                if key == "image":
                    self.dropped += 1
            self.cond.notify_all()

    def __len__(self) -> int:
        with self.cond:
            return len(self._streams["image"])

    @staticmethod
    def _nearest(q: list[Stamped], t: float) -> tuple[int, float]:
        """Index of the stamp in ``q`` nearest ``t`` and its distance (-1, inf when empty)."""
        best, dist = -1, float("inf")
        for k, s in enumerate(q):
            d = abs(s.stamp - t)
            if d < dist:
                best, dist = k, d
        return best, dist

    def take(self) -> tuple[tuple[Stamped, Stamped] | None, list[Problem]]:
        """``((image, scan) or None, problems)``: the newest image with a scan within the
        tolerance and that scan, both removed with everything older; ``problems`` lists the
        messages discarded as unpairable (for the caller's warning)."""
        with self.cond:
            images, scans = self._streams["image"], self._streams["scan"]
            problems = self._discard_unpairable(images, scans, "image") + self._discard_unpairable(scans, images, "scan")
            for i in range(len(images) - 1, -1, -1):
                j, d = self._nearest(scans, images[i].stamp)
                if j >= 0 and d <= self.tolerance:
                    pair = (images[i], scans[j])
                    self.dropped += i  # older images, never processed
                    del images[: i + 1]
                    del scans[: j + 1]
                    self.pairs += 1
                    return pair, problems
            return None, problems

    def _discard_unpairable(self, q: list[Stamped], other: list[Stamped], key: str) -> list[Problem]:
        """Remove the messages of ``q`` that no later message of ``other`` can pair with: none
        of ``other`` within the tolerance, and ``other`` has already moved past them."""
        if not other:
            return []
        newest = other[-1].stamp
        out, keep = [], []
        for s in q:
            _, d = self._nearest(other, s.stamp)
            if d > self.tolerance and newest > s.stamp + self.tolerance:
                out.append(Problem(key, s.stamp, d))
            else:
                keep.append(s)
        if out:
            q[:] = keep
            self.unpaired += len(out)
            self.unpaired_by[key] += len(out)
        return out

    def wait(self, timeout: float) -> None:
        """Block until a message arrives or ``timeout`` seconds pass."""
        with self.cond:
            self.cond.wait(timeout)


class OdomBuffer:
    """Recent odometry poses ``T_odom_child`` (4x4 float64) by stamp, interpolated with
    :meth:`trav.data.Trajectory.interpolate` (linear translation, SLERP rotation) between the
    two poses around the query time.

    Args:
        history: seconds of poses kept behind the newest.
        tol: a query this close (s) beyond either end still counts as inside the span.
        jump: a stamp this many seconds behind the newest means the clock restarted (a bag
            replayed from its start): the poses kept are cleared (counted in ``restarts``).
    """

    def __init__(self, history: float = 10.0, tol: float = 1e-6, jump: float = 1.0):
        self.history, self.tol, self.jump = float(history), float(tol), float(jump)
        self.times: list[float] = []
        self.poses: list[np.ndarray] = []
        self.out_of_order = self.restarts = 0
        self.cond = threading.Condition()

    def add(self, stamp: float, pose: np.ndarray) -> None:
        """Append a pose; one not newer than the last is ignored and counted, one more than
        ``jump`` seconds older starts the buffer afresh."""
        with self.cond:
            if self.times and stamp < self.times[-1] - self.jump:
                self.times.clear()
                self.poses.clear()
                self.restarts += 1
            if self.times and stamp <= self.times[-1]:
                self.out_of_order += 1
                return
            self.times.append(float(stamp))
            self.poses.append(np.asarray(pose, dtype=np.float64))
            cut = bisect.bisect_left(self.times, self.times[-1] - self.history)
            if cut > 0:
                del self.times[:cut], self.poses[:cut]
            self.cond.notify_all()

    def after(self, t: float) -> tuple[int, list[float], list[np.ndarray]]:
        """``(restarts, stamps, poses)``: the poses kept with a stamp later than ``t``, in
        order, and the restart count they belong to (the node hands them to its learner)."""
        with self.cond:
            j = bisect.bisect_right(self.times, t)
            return self.restarts, self.times[j:], self.poses[j:]

    def pose_at(self, t: float) -> tuple[np.ndarray | None, str]:
        """``(pose, "ok")`` at time ``t``; ``(None, "later")`` when ``t`` is past the newest
        pose or there is none yet (odometry may still arrive); ``(None, "earlier")`` when ``t``
        is before the oldest pose kept (it never will)."""
        with self.cond:
            times = self.times
            if not times or t > times[-1] + self.tol:
                return None, "later"
            if t < times[0] - self.tol:
                return None, "earlier"
            # the poses around t, one more on each side: scipy's Slerp then picks the same
            # interval as it does on the whole trajectory (the offline Sequence's poses)
            j = bisect.bisect_left(times, t)
            lo, hi = max(0, j - 1), min(len(times), j + 2)
            traj = Trajectory(np.asarray(times[lo:hi]), np.stack(self.poses[lo:hi]))
        poses, valid = traj.interpolate(t, tol=self.tol)
        return (poses[0], "ok") if valid[0] else (None, "earlier")

    def wait_pose(self, t: float, timeout: float) -> tuple[np.ndarray | None, str]:
        """:meth:`pose_at`, waiting up to ``timeout`` seconds (wall clock) while it says
        ``"later"`` for odometry to reach ``t``."""
        deadline = time.monotonic() + timeout
        while True:
            pose, status = self.pose_at(t)
            left = deadline - time.monotonic()
            if status != "later" or left <= 0:
                return pose, status
            with self.cond:
                self.cond.wait(min(left, 0.05))
