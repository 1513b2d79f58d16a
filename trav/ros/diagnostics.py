"""The node's counters, its throttled warnings and its ``~/diagnostics`` message.

``diagnostic_msgs/DiagnosticArray`` with one ``DiagnosticStatus`` named ``trav``, whose
``values`` (strings, as the message type has them) are:

* ``frames``: pairs processed (a traversability image published for each);
* ``dropped``: images never processed because a newer pair was (the node fell behind);
* ``unpaired``: images or scans with no partner within ``pair_tolerance``
  (``unpaired_images``, ``unpaired_scans``: each stream's share);
* ``images_received``, ``scans_received``: messages the input subscriptions got (fewer than
  the camera and the LiDAR sent: lost in the middleware, see docs/ros2.md);
* ``skipped``: pairs skipped for bad input (encoding, fields, image size);
* ``no_pose``: scans whose pose could not be interpolated (no map update);
* ``map_updates``, ``maps_published``;
* ``step_ms_last`` / ``step_ms_p50`` / ``step_ms_p90``: decode + predict + publish of the
  traversability image, per pair (the last 100);
* ``wait_ms_p50`` / ``wait_ms_p90``: from the pair's arrival (the later of image and scan)
  to that publication: the node's own latency;
* ``stamp_age_ms_p50`` / ``_p90``: wall clock minus the camera stamp at publication (an
  end-to-end latency when the sensors stamp with the wall clock);
* ``map_ms_p50`` / ``_p90``: one map update (``TraversabilityMap.update``: fusing the
  scan), after the traversability image is out;
* ``map_publish_ms_p50`` / ``_p90``: building and publishing ``~/map`` and ``~/elevation``
  (the geometric layer is computed here, at ``map_rate``, not per scan);
* with ``adapt:=true`` (:meth:`trav.ros.adapt.NodeLearner.values`): ``adapt_frames_fed``
  (frames handed to the learner), ``adapt_frames_labelled``, ``adapt_frames_skipped`` (the
  labeler's SkipFrame), ``adapt_frames_waiting`` (for their look-ahead),
  ``adapt_evicted_unlabelled``, ``adapt_replay`` (the replay buffer's size), ``adapt_steps``
  (gradient steps), ``adapt_weight_version`` (the step count of the weights the predictor
  holds), ``adapt_handovers``, ``adapt_prediction_weights`` (the version the last published
  traversability was computed with), ``adapt_loss_last``, ``adapt_label_lag_s`` (drive seconds
  from a frame to its label, mean), ``adapt_failed`` (1: the learner died; prediction goes on).

Level OK, WARN when anything was dropped, skipped or had no pose (or the learner died).
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np


class Warner:
    """``warn(topic, problem, text)``: log ``text`` (which names the topic) at most once per
    ``every`` seconds per ``(topic, problem)``, saying how many were held back since."""

    def __init__(self, logger, every: float):
        self.logger, self.every = logger, float(every)
        self._last: dict[tuple[str, str], float] = {}
        self._held: dict[tuple[str, str], int] = {}

    def __call__(self, topic: str, problem: str, text: str) -> None:
        key, now = (topic, problem), time.monotonic()
        if now - self._last.get(key, -1e18) < self.every:
            self._held[key] = self._held.get(key, 0) + 1
            return
        held = self._held.pop(key, 0)
        self._last[key] = now
        self.logger.warning(text + (f" ({held} more like it since the last warning)" if held else ""))


class Stats:
    """Counters and the latencies of the last 100 published frames (seconds)."""

    def __init__(self, window: int = 100):
        self.frames = self.skipped = self.no_pose = self.map_updates = self.maps = 0
        self.step: deque[float] = deque(maxlen=window)
        self.wait: deque[float] = deque(maxlen=window)
        self.age: deque[float] = deque(maxlen=window)
        self.map_s: deque[float] = deque(maxlen=window)
        self.map_pub_s: deque[float] = deque(maxlen=window)

    def published(self, stamp: float, step_s: float, wait_s: float) -> None:
        self.frames += 1
        self.step.append(step_s)
        self.wait.append(wait_s)
        self.age.append(time.time() - stamp)

    @staticmethod
    def pct(values, q: float) -> float:
        return float(np.percentile(np.asarray(values), q)) * 1e3 if len(values) else float("nan")


def diagnostics_msg(node, stamp):
    """The node's ``DiagnosticArray`` (see the module docstring) stamped ``stamp``."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from std_msgs.msg import Header

    s, q = node.stats, node.pairs
    vals = {"frames": s.frames, "dropped": q.dropped, "unpaired": q.unpaired,
            "unpaired_images": q.unpaired_by["image"], "unpaired_scans": q.unpaired_by["scan"],
            "images_received": q.received["image"], "scans_received": q.received["scan"], "skipped": s.skipped,
            "no_pose": s.no_pose, "map_updates": s.map_updates, "maps_published": s.maps,
            "step_ms_last": s.step[-1] * 1e3 if s.step else float("nan"),
            "step_ms_p50": s.pct(s.step, 50), "step_ms_p90": s.pct(s.step, 90),
            "wait_ms_p50": s.pct(s.wait, 50), "wait_ms_p90": s.pct(s.wait, 90),
            "stamp_age_ms_p50": s.pct(s.age, 50), "stamp_age_ms_p90": s.pct(s.age, 90),
            "map_ms_p50": s.pct(s.map_s, 50), "map_ms_p90": s.pct(s.map_s, 90),
            "map_publish_ms_p50": s.pct(s.map_pub_s, 50), "map_publish_ms_p90": s.pct(s.map_pub_s, 90)}
    adapt = getattr(node, "adapt", None)
    if adapt is not None:
        vals.update(adapt.values())
    bad = q.dropped + q.unpaired + s.skipped + s.no_pose + int(bool(adapt is not None and adapt.failed))
    st = DiagnosticStatus(level=DiagnosticStatus.WARN if bad else DiagnosticStatus.OK, name="trav",
                          message=f"{s.frames} frames, {q.dropped} dropped, {s.skipped} skipped, {s.no_pose} without pose",
                          hardware_id=node.get_fully_qualified_name(),
                          values=[KeyValue(key=k, value=f"{v:.3f}" if isinstance(v, float) else str(v)) for k, v in vals.items()])
    return DiagnosticArray(header=Header(stamp=stamp), status=[st])


def diagnostics_values(msg) -> dict[str, float]:
    """A received ``DiagnosticArray`` of the node -> ``{key: float}`` (for tests, the bench)."""
    return {kv.key: float(kv.value) for st in msg.status if st.name == "trav" for kv in st.values}
