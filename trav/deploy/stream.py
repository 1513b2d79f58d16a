"""What an online learner keeps of a stream: a bounded ring of delivered frames and poses with
a *causal* :class:`~trav.data.Sequence` view over them, and a bounded replay buffer.

Causality (``DESIGN.md``, "On the robot"): anything that runs on a stream reads only what the
stream has delivered. :class:`FrameRing` holds the frames and poses pushed so far and nothing
else; :meth:`FrameRing.view` builds a :class:`~trav.data.Sequence` whose frames are the ring's
frames and whose trajectory is the delivered poses, so a labeler's future footprint
(:meth:`Sequence.future`) can only use poses that have arrived. :meth:`FrameRing.ready` says
when a frame's look-ahead is complete: from then on the delivered poses give exactly the
selection ``Sequence.future`` makes on the whole drive, so the online label of the frame equals
the offline one (``tests/test_online.py`` checks this).

Frames follow :mod:`trav.data`: ``pose`` is ``T_world_lidar`` (4, 4) float64 at the frame's
``timestamp`` (seconds, the poses' clock).
"""

from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np

from trav.data import Frame, Sequence, Trajectory

EPS = 1e-6  # s: Sequence.future's "after the frame" margin


class FrameRing:
    """A bounded ring of the frames delivered so far and the poses that came with them.

    Args:
        capacity: most frames kept (the oldest is evicted, unlabelled, when a new one arrives).
        frame_poses: each pushed frame's own ``pose`` joins the trajectory (a stream without a
            separate odometry topic). ``False``: the trajectory is only what :meth:`push_pose`
            delivers (an odometry stream, e.g. a drive's 10 Hz ``poses.txt``).

    Frames of one drive only: a frame of another ``sequence`` clears the ring and the poses.
    A frame or pose not later than the last one delivered is refused (counted in
    ``out_of_order``), as a :class:`Trajectory` needs strictly increasing times.
    """

    def __init__(self, capacity: int, *, frame_poses: bool = True):
        if int(capacity) < 1:
            raise ValueError(f"ring capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.frame_poses = bool(frame_poses)
        self.frames: deque[Frame] = deque()
        self.pose_times: deque[float] = deque()
        self.poses: deque[np.ndarray] = deque()
        self.sequence: str | None = None
        self.evicted = 0  # frames pushed out of the ring before they were labelled
        self.out_of_order = 0
        self.latest = -np.inf  # s: the newest timestamp delivered (frame or pose)
        self.last_frame_t = -np.inf  # s: the newest frame's timestamp delivered

    def __len__(self) -> int:
        return len(self.frames)

    # -- delivery ----------------------------------------------------------------------------
    def push(self, frame: Frame) -> Frame | None:
        """Append a delivered frame; returns the frame evicted to make room (or ``None``)."""
        if self.sequence is not None and frame.sequence != self.sequence:
            self.evicted += len(self.frames)
            self.frames.clear()
            self.pose_times.clear()
            self.poses.clear()
            self.latest = self.last_frame_t = -np.inf
        self.sequence = frame.sequence
        t = float(frame.timestamp)
        if self.frames and t <= float(self.frames[-1].timestamp):
            self.out_of_order += 1
            return None
        if self.frame_poses and frame.pose is not None:
            self.push_pose(t, frame.pose)
        self.frames.append(frame)
        self.latest = max(self.latest, t)
        self.last_frame_t = t
        out = None
        if len(self.frames) > self.capacity:
            out = self.frames.popleft()
            self.evicted += 1
            self._prune_poses()
        return out

    def push_pose(self, t: float, pose: np.ndarray) -> None:
        """Append a delivered pose ``T_world_lidar`` (4, 4) at time ``t`` (s)."""
        t = float(t)
        if self.pose_times and t <= self.pose_times[-1]:
            if t < self.pose_times[-1]:
                self.out_of_order += 1
            return  # the same stamp twice (a frame's pose equal to the odometry's): one pose
        self.pose_times.append(t)
        self.poses.append(np.asarray(pose, np.float64))
        self.latest = max(self.latest, t)

    def remove(self, frame: Frame) -> bool:
        """Take a frame out of the ring (labelled or skipped for good); ``False`` where it had
        already been evicted meanwhile (it is then not counted as evicted unlabelled)."""
        for k, f in enumerate(self.frames):
            if f is frame:
                del self.frames[k]
                self._prune_poses()
                return True
        self.evicted -= 1
        return False

    def _prune_poses(self) -> None:
        """Drop the poses no ring frame needs (keep the last one at or before the oldest
        frame: its pose is interpolated from it). With no frame waiting, the poses after the
        newest frame delivered stay: a stream whose odometry runs ahead of its frames (the
        ROS node delivers a frame once the odometry has passed its stamp) still has them
        for the next frame, which can only be later than that one."""
        if not self.frames:
            keep_from = self.last_frame_t if np.isfinite(self.last_frame_t) else self.latest
        else:
            keep_from = float(self.frames[0].timestamp)
        while len(self.pose_times) > 1 and self.pose_times[1] <= keep_from:
            self.pose_times.popleft()
            self.poses.popleft()

    # -- reading -----------------------------------------------------------------------------
    def poses_after(self, t: float) -> int:
        """How many delivered poses lie strictly after time ``t`` (beyond :data:`EPS`)."""
        times = np.fromiter(self.pose_times, np.float64, len(self.pose_times))
        return int(len(times) - np.searchsorted(times, t + EPS, side="left"))

    def ready(self, frame: Frame, n_future: int, horizon_s: float | None) -> bool:
        """Whether ``frame``'s look-ahead has arrived: ``n_future`` poses after it, or (with
        ``horizon_s``) a pose at least ``horizon_s`` seconds after it. Either way
        ``Sequence.future(i, n_future, horizon_s)`` on the delivered poses is the selection
        the whole drive would give."""
        t = float(frame.timestamp)
        if self.poses_after(t) >= int(n_future):
            return True
        return horizon_s is not None and bool(self.pose_times) and self.pose_times[-1] >= t + float(horizon_s)

    def view(self, frames: list[Frame] | None = None) -> tuple[Sequence, list[Frame]]:
        """A :class:`Sequence` over the ring's frames (or ``frames``, a snapshot of them) and the
        delivered poses, and those frames re-indexed into it (``index`` = position in the view;
        everything else is the delivered frame's). Its loader returns only those frames."""
        frames = list(self.frames) if frames is None else list(frames)
        times = np.fromiter(self.pose_times, np.float64, len(self.pose_times))
        traj = Trajectory(times, np.stack(list(self.poses))) if len(times) else None
        viewed = [dataclasses.replace(f, index=j) for j, f in enumerate(frames)]
        calib = viewed[0].calib if viewed else None
        seq = Sequence(name=self.sequence or "stream", calib=calib,
                       frame_ids=[f.frame_id for f in viewed],
                       timestamps=np.array([f.timestamp for f in viewed], np.float64),
                       trajectory=traj, loader=viewed.__getitem__, meta={"stream": True})
        return seq, viewed


class ReplayBuffer:
    """A bounded buffer of training items (dicts of tensors, the batch contract).

    Args:
        capacity: most items kept.
        policy: ``"fifo"`` (the newest ``capacity`` items: follows the scene as it changes) or
            ``"reservoir"`` (a uniform sample of every item ever added: keeps old scenes).
        seed: the reservoir's and the sampling's random stream.
    """

    POLICIES = ("fifo", "reservoir")

    def __init__(self, capacity: int, policy: str = "fifo", seed: int = 0):
        if int(capacity) < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        if policy not in self.POLICIES:
            raise ValueError(f"replay policy must be one of {self.POLICIES}, got {policy!r}")
        self.capacity, self.policy = int(capacity), policy
        self.items: list[dict] = []
        self.seen = 0  # items ever added
        self.rng = np.random.default_rng(seed)
        self._next = 0  # fifo: the slot to overwrite next

    def __len__(self) -> int:
        return len(self.items)

    def add(self, item: dict) -> None:
        self.seen += 1
        if len(self.items) < self.capacity:
            self.items.append(item)
            return
        if self.policy == "fifo":
            self.items[self._next] = item
            self._next = (self._next + 1) % self.capacity
        else:  # reservoir (Vitter's algorithm R): keep item n with probability capacity / n
            j = int(self.rng.integers(0, self.seen))
            if j < self.capacity:
                self.items[j] = item

    def sample(self, k: int) -> list[dict]:
        """``min(k, len)`` distinct items, uniformly at random."""
        k = min(int(k), len(self.items))
        idx = self.rng.choice(len(self.items), size=k, replace=False)
        return [self.items[int(i)] for i in idx]
