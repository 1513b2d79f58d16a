"""``adapt:=true``: the node's :class:`~trav.deploy.online.OnlineLearner` (docs/ros2.md).

The learner starts from the node's checkpoint and shares the node's one
:class:`~trav.deploy.predictor.Predictor`: each hand-over replaces ``predictor.model`` by one
reference assignment, and a prediction reads the model once, so it runs on the old or the new
weights, never a mix (:class:`~trav.deploy.prediction.Prediction` ``weights`` says which).
Labeling and training run on the learner's own thread (``trav-online-learner``); the node's
worker only queues.

What the learner gets, all from the node's worker thread, in order: each frame the node
processed *and* fused into its map (image, scan without its no-returns, the pose interpolated
at the scan's stamp, calib, stamp), then the odometry poses received after the last one handed
over. Poses go on being handed over while frames wait for their look-ahead; with none waiting
they wait in the node's odometry buffer until the next frame (so a node whose camera stops
does not fill the learner with poses). The learner reads only what was handed to it, so it
never sees a frame or a pose the node has not received (``trav.deploy.stream``). A clock
restart (a replayed bag, :class:`~trav.ros.pairing.OdomBuffer` ``restarts``) starts a new
drive: the learner's ring and poses are cleared, its network and replay buffer stay.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trav.data import Frame
from trav.ros import params as P


class NodeLearner:
    """The node's learner: built from the parameters, fed by the worker, summarised for
    ``~/diagnostics``, saved on shutdown. Raises :class:`~trav.errors.ConfigError` for a bad
    ``adapt_*`` parameter."""

    def __init__(self, values: dict, logger):
        from trav.deploy.online import OnlineLearner

        self.logger = logger
        labeler = P.build_labeler(values)
        thr = None if values["threshold"] < 0 else values["threshold"]
        self.learner = OnlineLearner.from_checkpoint(values["checkpoint"], labeler, device=values["device"],
                                                     threshold=thr, precision=values["precision"],
                                                     source="parameter checkpoint", **P.learner_kwargs(values))
        self.predictor = self.learner.predictor
        self.save_to = values["adapt_save"]
        self.start_step = self.learner.step_count
        self._pose_t = -np.inf  # stamp of the last pose handed over
        self._restarts: int | None = None  # the odometry's restart count of the last frame
        self.fed = 0  # frames handed over
        self.failed: str | None = None  # the worker's error: adaptation stopped, prediction goes on
        self.last_weights = 0  # Prediction.weights of the node's last published traversability

    def start(self) -> None:
        self.learner.start()

    # ---- from the node's worker thread ----------------------------------------------------------
    def feed(self, rgb: np.ndarray, points: np.ndarray, calib, pose: np.ndarray, t: float, odom) -> None:
        """Hand over one processed frame (its pose interpolated at ``t``), then the new odometry."""
        if self.failed:
            return
        restarts = odom.restarts
        if restarts != self._restarts:  # a new clock: a new drive for the learner, poses from its start
            self._restarts, self._pose_t = restarts, -np.inf
        keep = np.isfinite(points).all(axis=1)
        frame = Frame(image=rgb, points=points if keep.all() else points[keep], calib=calib, pose=pose,
                      timestamp=float(t), sequence=f"live-{restarts}", index=self.fed, frame_id=str(self.fed))
        if self._call(self.learner.push, frame):
            self.fed += 1
            self.poses(odom)

    def poses(self, odom, waiting_only: bool = False) -> None:
        """Hand over the odometry received since the last pose handed over (``waiting_only``:
        only while frames wait for their look-ahead, and on the clock of the last frame)."""
        if self.failed or (waiting_only and not len(self.learner.ring)):
            return
        restarts, times, poses = odom.after(self._pose_t)
        if restarts != self._restarts:
            return  # the clock restarted after the last frame: its poses go with the next frame
        for t, T in zip(times, poses, strict=True):
            if not self._call(self.learner.push_pose, t, T):
                return
            self._pose_t = t

    def _call(self, fn, *args) -> bool:
        try:
            fn(*args)
            return True
        except RuntimeError as e:  # the learner's worker died: say so once, keep predicting
            self.failed = str(e)
            self.logger.error(f"adapt: {e}; adaptation stopped, the node goes on predicting with the "
                              f"weights of step {self.learner.published_step}")
            return False

    # ---- state ---------------------------------------------------------------------------------
    def values(self) -> dict[str, float]:
        """``adapt_*`` values of ``~/diagnostics`` (docs/ros2.md)."""
        s = self.learner.summary()
        losses = self.learner.losses
        return {"adapt_frames_fed": self.fed, "adapt_frames_labelled": int(s.get("frames_labelled", 0)),
                "adapt_frames_skipped": int(sum(v for k, v in s.items() if k.startswith("skipped/"))),
                "adapt_frames_waiting": int(s["ring"]), "adapt_evicted_unlabelled": int(s["evicted_unlabelled"]),
                "adapt_replay": int(s["replay"]), "adapt_steps": int(s["steps"]),
                "adapt_weight_version": int(self.learner.published_step),
                "adapt_handovers": int(s.get("handovers", 0)), "adapt_prediction_weights": int(self.last_weights),
                "adapt_loss_last": losses[-1] if losses else float("nan"),
                "adapt_label_lag_s": s.get("label_lag_s", float("nan")), "adapt_failed": int(bool(self.failed))}

    # ---- shutdown ------------------------------------------------------------------------------
    def close(self) -> str:
        """Stop the learner (its last weights handed over) and save to ``adapt_save`` if set;
        returns the line to log. Raises what saving raised (``OSError``)."""
        try:
            self.learner.stop(publish=True)
        except RuntimeError as e:
            self.failed = self.failed or str(e)
        steps = self.learner.step_count - self.start_step
        what = f"{steps} steps on {int(self.learner.stats['frames_labelled'])} labelled frames"
        if not self.save_to:
            return f"adapt: {what}; the adapted weights are not saved (adapt_save is empty)"
        path = self.learner.save(self.save_to)
        return f"adapt: {what}; adapted checkpoint (step {self.learner.step_count}) saved to {Path(path).resolve()}"
