"""Learning while driving: online self-supervised adaptation of the predictor's network.

    predictor = Predictor.from_checkpoint("other_world.ckpt")       # or OnlineLearner.from_scratch
    learner = OnlineLearner(predictor, labeler, model_cfg=net.model_cfg)
    learner.start()                        # background worker: labels, gradient steps, hand-over
    for frame in stream:                   # the robot's frames, in order, as they arrive
        pred = predictor(frame.image, frame.points, frame.calib)   # always a whole model
        learner.push(frame)                # never blocks on labeling or training
    learner.stop(); learner.save("adapted.ckpt")

or with a simulated clock (``stages=[adapt]``, tests): ``learner.push(frame)`` then
``learner.step()`` (labels what is ready, runs the steps the budget allows) in one thread.

What happens to a frame:

1. :meth:`OnlineLearner.push` puts it into a bounded ring (:class:`~trav.deploy.stream.FrameRing`:
   image, scan, pose, calib) and accrues the compute budget by the drive time it adds
   (``steps_per_s`` gradient steps and ``labels_per_s`` labels per second of drive).
2. Once the delivered poses reach the labeler's look-ahead beyond it (``n_future`` poses or
   ``horizon_s`` seconds, :meth:`FrameRing.ready`), it is labelled with the configured labeler
   on a causal :class:`~trav.data.Sequence` view of the delivered frames and poses: the label
   can use no pose that has not arrived, and equals the offline label of the frame.
3. Its network inputs and labels (:func:`trav.datasets.datamodule.frame_item`, the training
   data's own code; the GT is dropped: it never trains) enter a bounded replay buffer
   (:class:`~trav.deploy.stream.ReplayBuffer`, FIFO or reservoir).
4. Gradient steps with the configured loss (the paper's refined loss) sample batches from the
   replay buffer and train a *private* copy of the network (a
   :class:`~trav.models.module.TravLightningModule`, so a checkpoint is the train stage's).
5. Every ``publish_every`` steps a fresh eval-mode copy of the trained network replaces
   ``predictor.model`` by one reference assignment: a prediction running at that moment keeps
   the model it started with, so no prediction ever sees a half-updated model.

Simplified (see ``docs/online.md``): a constant learning rate (no warm-up / cosine), no
augmentation, no LiDAR-encoder pretraining phase; the replay buffer is not saved.
"""

from __future__ import annotations

import copy
import logging
import os
import threading
import time
from collections import Counter, deque
from pathlib import Path

import numpy as np
import torch

from trav.data import Frame
from trav.deploy.predictor import Predictor, resolve_device
from trav.deploy.stream import FrameRing, ReplayBuffer
from trav.labelers.base import Labeler, SkipFrame

log = logging.getLogger("trav.online")

#: top-level checkpoint key of the learner's own state: ``{"step", "frames_labelled", ...}``
ONLINE_KEY = "trav_online"
TRAIN_KEYS = ("image", "lidar", "dense", "dense_masked", "sparse")  # what a replay item keeps


def labeler_lookahead(labeler: Labeler) -> tuple[int, float | None]:
    """``(n_future, horizon_s)`` of a labeler's future footprint: its own ``n`` / ``horizon_s``
    where it has them (the footprint labeler's ``horizon_s``), else its robot footprint's."""
    fp = getattr(labeler, "footprint", None)
    n = int(getattr(labeler, "n_future", None) or getattr(fp, "n_future", 100))
    h = getattr(labeler, "horizon_s", None)
    if h is None:
        h = getattr(fp, "horizon_s", None)
    return n, None if h is None else float(h)


class OnlineLearner:
    """Fine-tunes the predictor's network on self-supervised labels of the stream it predicts.

    Args:
        predictor: the :class:`~trav.deploy.predictor.Predictor` the robot predicts with; its
            ``model`` is replaced (never modified in place) on each hand-over.
        labeler: a registered :class:`~trav.labelers.base.Labeler` (``footprint``, ``ours``...).
        model_cfg: the network's config (``LoadedNetwork.model_cfg``, ``conf/model/*.yaml``):
            the checkpoint records it.
        loss_cfg: the loss (default the paper's ``{"name": "refined"}``).
        ring: most frames kept waiting for their look-ahead.
        replay: most labelled items kept; ``policy``: ``"fifo"`` or ``"reservoir"``.
        batch_size: items per gradient step (fewer while the buffer holds fewer).
        lr, weight_decay: AdamW, constant learning rate (default: conf/config.yaml adapt.lr; docs/online.md says how it was chosen).
        steps_per_s: gradient steps per second of drive (the compute budget).
        labels_per_s: labels per second of drive (``None``: every ready frame).
        max_backlog_s: budget not spent within this many seconds of drive is dropped (a slow
            machine runs behind by at most this much, it does not pile up work).
        publish_every: hand the predictor new weights every this many steps.
        horizon_s, n_future: the look-ahead a frame waits for (default the labeler's,
            :func:`labeler_lookahead`).
        frame_poses: the frames' own poses make the trajectory (``False``: only
            :meth:`push_pose`'s odometry does).
        sparse_dilation: the refined-loss mask's dilation (``train.sparse_dilation``).
        device: where the training copy lives (default the predictor's device).
        seed: sampling and reservoir random stream.
    """

    def __init__(self, predictor: Predictor, labeler: Labeler, *, model_cfg: dict,
                 loss_cfg: dict | None = None, ring: int = 64, replay: int = 256, policy: str = "fifo",
                 batch_size: int = 4, lr: float = 1e-3, weight_decay: float = 1e-4,
                 steps_per_s: float = 2.0, labels_per_s: float | None = None, max_backlog_s: float = 5.0,
                 publish_every: int = 10, horizon_s: float | None = None, n_future: int | None = None,
                 frame_poses: bool = True, sparse_dilation: int = 5, device: str | torch.device | None = None,
                 seed: int = 0):
        from trav.models.module import TravLightningModule

        self.predictor, self.labeler = predictor, labeler
        n, h = labeler_lookahead(labeler)
        self.n_future = int(n_future) if n_future is not None else n
        self.horizon_s = float(horizon_s) if horizon_s is not None else h
        self.ring = FrameRing(ring, frame_poses=frame_poses)
        self.replay = ReplayBuffer(replay, policy, seed=seed)
        self.batch_size, self.publish_every = int(batch_size), max(1, int(publish_every))
        self.steps_per_s = float(steps_per_s)
        self.labels_per_s = None if labels_per_s is None else float(labels_per_s)
        self.max_backlog_s = float(max_backlog_s)
        self.sparse_dilation = int(sparse_dilation)
        self.device = resolve_device(device if device is not None else predictor.device)
        cfg = copy.deepcopy(dict(model_cfg))
        if isinstance(cfg.get("image_encoder"), dict):
            cfg["image_encoder"] = {**cfg["image_encoder"], "weights": None}  # replaced just below
        self.module = TravLightningModule(cfg, dict(loss_cfg or {"name": "refined"}), lr=float(lr),
                                          weight_decay=float(weight_decay), optimizer="adamw",
                                          warmup_epochs=0.0, image_size=list(predictor.size))
        self.module.model.load_state_dict(predictor.model.state_dict())
        self.module.to(self.device).train()
        self.optimizer = torch.optim.AdamW(self.module.model.parameters(), lr=float(lr),
                                           weight_decay=float(weight_decay))
        self.step_count = 0  # gradient steps taken, across restarts
        self.published_step = 0  # the step count of the weights the predictor holds
        self.stats: Counter = Counter()  # frames_pushed, frames_labelled, skipped/<reason>, ...
        # the last 1000: drive seconds from a frame's time to its label, and the step losses
        self.label_lag_s: deque[float] = deque(maxlen=1000)
        self.losses: deque[float] = deque(maxlen=1000)
        self._step_budget = 0.0  # steps owed by the drive time delivered so far
        self._label_budget = 0.0
        self._drive_t: float | None = None  # timestamp of the last frame delivered
        self._data = threading.Lock()  # ring, replay, budgets
        self._train = threading.Lock()  # the private network and its optimiser
        self._labeling = threading.Lock()  # one labeler call at a time (worker or step())
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._ended = False  # end_of_stream(): no more poses will come

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def from_checkpoint(cls, path: str | Path, labeler: Labeler, *, device: str | torch.device = "auto",
                        threshold: float | None = None, precision: str = "32",
                        source: str = "adapt.checkpoint=PATH", **kw) -> OnlineLearner:
        """A learner (and its predictor, at ``precision``) from a checkpoint of ``stages=[train]``
        or of :meth:`save`; from the latter it continues: the step count and the optimiser's
        state come back (the replay buffer and the ring do not: they refill from the stream).
        ``source``: the setting that names the path, for the errors' hints."""
        from trav.deploy.checkpoint import load_network

        net = load_network(path, source=source)
        thr = threshold if threshold is not None else (net.threshold if net.threshold is not None else 0.5)
        predictor = Predictor(net.model, net.image_size, threshold=thr, device=device, precision=precision)
        ckpt = torch.load(str(path), map_location="cpu", weights_only=True)
        loss_cfg = (ckpt.get("hyper_parameters") or {}).get("loss_cfg")
        learner = cls(predictor, labeler, model_cfg=net.model_cfg, loss_cfg=kw.pop("loss_cfg", loss_cfg), **kw)
        rec = ckpt.get(ONLINE_KEY)
        if rec is not None:
            learner.step_count = learner.published_step = int(rec["step"])
            predictor.model.weight_version = learner.step_count  # the version it continues from
            learner.stats.update({k: int(v) for k, v in (rec.get("stats") or {}).items()})
            states = ckpt.get("optimizer_states") or []
            if states:
                learner.optimizer.load_state_dict(states[0])
        return learner

    @classmethod
    def from_scratch(cls, model_cfg: dict, image_size: tuple[int, int], labeler: Labeler, *,
                     device: str | torch.device = "auto", seed: int = 0, threshold: float = 0.5,
                     **kw) -> OnlineLearner:
        """A learner and its predictor on a freshly initialised ``model_cfg`` network (seeded;
        the image encoder's pretrained weights as ``model_cfg`` says)."""
        import trav.models  # noqa: F401  (registers the networks)
        from trav.registry import MODELS

        torch.manual_seed(int(seed))
        predictor = Predictor(MODELS.build(copy.deepcopy(dict(model_cfg))), image_size,
                              threshold=threshold, device=device)
        return cls(predictor, labeler, model_cfg=model_cfg, seed=seed, **kw)

    # -- the stream --------------------------------------------------------------------------
    def push(self, frame: Frame) -> None:
        """Deliver the next frame (with its ``pose`` and ``timestamp``). Cheap: it is queued;
        labeling and training happen in :meth:`step` or on the background worker."""
        self._raise_worker_error()
        with self._data:
            t = float(frame.timestamp)
            if self._drive_t is not None and frame.sequence == self.ring.sequence and t > self._drive_t:
                dt = t - self._drive_t
                cap_s = self.max_backlog_s
                self._step_budget = min(self._step_budget + self.steps_per_s * dt, self.steps_per_s * cap_s)
                if self.labels_per_s is not None:
                    self._label_budget = min(self._label_budget + self.labels_per_s * dt,
                                             max(1.0, self.labels_per_s * cap_s))
            self._drive_t = t
            self._ended = False
            if self.ring.push(frame) is not None:
                log.debug("frame %s left the ring unlabelled", frame.key)
            self.stats["frames_pushed"] += 1
        self._wake.set()

    def push_pose(self, t: float, pose: np.ndarray) -> None:
        """Deliver an odometry pose ``T_world_lidar`` (4, 4) at time ``t`` (s)."""
        with self._data:
            self.ring.push_pose(t, pose)
        self._wake.set()

    def end_of_stream(self) -> None:
        """No more poses will come: frames still waiting are labelled with the poses delivered
        (as the offline labelers do near a drive's end) on the next :meth:`label_ready`."""
        with self._data:
            self._ended = True
        self._wake.set()

    # -- labeling ----------------------------------------------------------------------------
    def label_ready(self, limit: int | None = None) -> int:
        """Label up to ``limit`` frames whose look-ahead has arrived (oldest first) and add them
        to the replay buffer; returns how many were labelled. The labeler runs outside the data
        lock, on a snapshot: a concurrent :meth:`push` never waits for it."""
        with self._labeling:
            return self._label_ready(limit)

    def _label_ready(self, limit: int | None) -> int:
        with self._data:
            ended = self._ended
            ready = [f for f in self.ring.frames
                     if ended or self.ring.ready(f, self.n_future, self.horizon_s)]
            if self.labels_per_s is not None:
                ready = ready[: int(self._label_budget)]
            if limit is not None:
                ready = ready[: int(limit)]
            if not ready:
                return 0
            snapshot = list(self.ring.frames)
            seq, viewed = self.ring.view(snapshot)
            latest = self._drive_t
        done = 0
        for frame in ready:
            j = next(k for k, f in enumerate(snapshot) if f is frame)
            item, skipped = self._label(seq, viewed[j], frame)
            with self._data:
                self.ring.remove(frame)
                if self.labels_per_s is not None:
                    self._label_budget = max(0.0, self._label_budget - 1.0)
                if skipped is not None:
                    self.stats[f"skipped/{skipped}"] += 1
                if item is not None:
                    self.replay.add(item)
                    self.stats["frames_labelled"] += 1
                    self.label_lag_s.append(float(latest) - float(frame.timestamp))
                    done += 1
        return done

    def _label(self, seq, viewed: Frame, frame: Frame) -> tuple[dict | None, str | None]:
        """``(replay item, None)``, or ``(None, the SkipFrame reason)``."""
        from trav.datasets.datamodule import frame_item

        try:
            if len(frame.points) == 0:
                raise SkipFrame("no points")
            result = self.labeler.label(seq, viewed).without_ego(frame.ego_mask)
        except SkipFrame as e:
            return None, str(e)
        item = frame_item(frame, result, image_size=self.predictor.size, mean=self.predictor.mean,
                          std=self.predictor.std, sparse_dilation=self.sparse_dilation)
        return {k: item[k] for k in TRAIN_KEYS}, None  # the GT never trains

    # -- training ----------------------------------------------------------------------------
    def train(self, steps: int) -> int:
        """Run ``steps`` gradient steps on batches from the replay buffer (none while it is
        empty); returns the steps taken. Hands the predictor new weights every
        ``publish_every`` steps."""
        taken = 0
        for _ in range(int(steps)):
            with self._data:
                if len(self.replay) == 0:
                    break
                items = self.replay.sample(self.batch_size)
            self.train_on(items)
            taken += 1
        return taken

    def train_on(self, items: list[dict]) -> float:
        """One gradient step on these replay items (dicts of :data:`TRAIN_KEYS` tensors);
        returns the loss."""
        batch = {k: torch.stack([it[k] for it in items]).to(self.device) for k in TRAIN_KEYS}
        with self._train:
            self.module.train()
            self.optimizer.zero_grad(set_to_none=True)
            lidar = batch["lidar"] if getattr(self.module.model, "uses_lidar", False) else None
            loss, _ = self.module.loss_fn(self.module(batch["image"], lidar), batch)
            loss.backward()
            self.optimizer.step()
            self.step_count += 1
            self.losses.append(float(loss.detach()))
            if self.step_count - self.published_step >= self.publish_every:
                self._publish_locked()
        return self.losses[-1]

    def publish(self) -> None:
        """Hand the predictor the current weights now (if any step was taken since the last)."""
        with self._train:
            if self.step_count != self.published_step:
                self._publish_locked()

    def _publish_locked(self) -> None:
        new = copy.deepcopy(self.module.model)
        for p in new.parameters():
            p.grad = None
            p.requires_grad_(False)
        new = new.to(self.predictor.device).eval()
        new.weight_version = int(self.step_count)  # Prediction.weights: which hand-over made a prediction
        self.predictor.model = new  # one reference assignment: the old model stays whole for its users
        self.published_step = self.step_count
        self.stats["handovers"] += 1

    def step(self, budget_steps: int | None = None, *, label_limit: int | None = None) -> dict:
        """One tick of the simulated clock: label the ready frames, then run ``budget_steps``
        gradient steps (default: the steps the drive time delivered so far has paid for).
        Returns ``{"labelled", "steps"}``."""
        self._raise_worker_error()
        labelled = self.label_ready(label_limit)
        if budget_steps is None:
            with self._data:
                budget_steps = int(self._step_budget)
        steps = self.train(budget_steps) if budget_steps > 0 else 0
        with self._data:
            self._step_budget = max(0.0, self._step_budget - steps)
        return {"labelled": labelled, "steps": steps}

    # -- background worker -------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """Whether the background worker is on (:meth:`start` .. :meth:`stop`)."""
        return self._thread is not None

    def start(self) -> None:
        """Run labeling and training on a background thread, within the budget."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._work, name="trav-online-learner", daemon=True)
        self._thread.start()

    def stop(self, publish: bool = True, save_to: str | Path | None = None) -> None:
        """Stop the worker (after its current label or step), hand over the last weights and,
        with ``save_to``, write the checkpoint (:meth:`save`); re-raises an exception the
        worker died of."""
        if self._thread is not None:
            self._stop.set()
            self._wake.set()
            self._thread.join()
            self._thread = None
        if publish:
            self.publish()
        self._raise_worker_error()
        if save_to is not None:
            self.save(save_to)

    def _work(self) -> None:
        try:
            while not self._stop.is_set():
                did = self.label_ready(limit=1)
                with self._data:
                    due = self._step_budget >= 1.0 and len(self.replay) > 0
                if due:
                    did += self.train(1)
                    with self._data:
                        self._step_budget = max(0.0, self._step_budget - 1.0)
                if not did:
                    self._wake.wait(0.05)
                    self._wake.clear()
        except BaseException as e:  # noqa: BLE001  (handed to the stream thread)
            self._error = e
            log.exception("online learner worker stopped")

    def _raise_worker_error(self) -> None:
        if self._error is not None:
            e, self._error = self._error, None
            raise RuntimeError(f"the online learner's worker failed: {type(e).__name__}: {e}") from e

    # -- checkpoint --------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the trained network as a ``stages=[train]`` checkpoint (``Predictor.from_checkpoint``,
        ``load_network``, ``TravLightningModule.load_from_checkpoint`` read it), with the
        optimiser's state and the learner's step count (:data:`ONLINE_KEY`), atomically."""
        import lightning.pytorch as pl

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with self._train:
            state = {k: v.detach().cpu().clone() for k, v in self.module.state_dict().items()}
            ckpt = {"state_dict": state, "hyper_parameters": dict(self.module.hparams),
                    "pytorch-lightning_version": pl.__version__, "epoch": 0,
                    "global_step": int(self.step_count),
                    "optimizer_states": [copy.deepcopy(self.optimizer.state_dict())],
                    "lr_schedulers": [],
                    ONLINE_KEY: {"step": int(self.step_count), "stats": dict(self.stats),
                                 "saved_at": time.time()}}
        tmp = path.with_name(f".{path.name}.tmp")
        torch.save(ckpt, str(tmp))
        os.replace(tmp, path)
        return path

    # -- state -------------------------------------------------------------------------------
    def summary(self) -> dict[str, float]:
        """Counters for logs and metrics (flat, floats)."""
        with self._data:
            out = {k: float(v) for k, v in self.stats.items()}
            out.update({"steps": float(self.step_count), "replay": float(len(self.replay)),
                        "ring": float(len(self.ring)), "evicted_unlabelled": float(self.ring.evicted),
                        "out_of_order": float(self.ring.out_of_order)})
            if self.label_lag_s:
                out["label_lag_s"] = float(np.mean(self.label_lag_s))
        return out
