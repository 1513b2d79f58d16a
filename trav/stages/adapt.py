"""``stages=[adapt]``: learn while driving, a drive replayed as the robot would have lived it.

The sequences of ``adapt.split`` are replayed one after another as one stream: for each frame,
the odometry poses up to its timestamp, then the frame. The live predictor (the network the
:class:`~trav.deploy.online.OnlineLearner` adapts) predicts each frame on arrival; the
learner labels frames with the run's ``labeler`` once their look-ahead has arrived and trains
within ``adapt.steps_per_s`` gradient steps per second of drive. Two clocks:

* simulated (default): after each frame, one :meth:`OnlineLearner.step` runs exactly the
  labels and steps the drive time so far has paid for, so the results do not depend on how
  fast the machine is;
* ``adapt.realtime=true``: the frames are delivered at their own rate by the wall clock and
  the learner works on its background thread: what it manages in time is what a robot on
  this machine would get (``adapt/steps`` against ``adapt/steps_budget``, ``adapt/label_lag_s``).

Three networks are scored against the GT, all at ``adapt.threshold`` (default 0.5; ``null``:
each at its own, the frozen and the adapting one at the start network's best-F1 threshold
from its own world, the ceiling at its checkpoint's or 0.5): ``frozen`` (the start, never updated), ``adapting`` and,
with ``adapt.offline_checkpoint``, ``offline`` (trained on this world's own labels: the ceiling; in ``stages=[label,train,adapt]`` the network this
run trained). Metrics (T in ``adapt.report_at_s``, drive seconds):

* ``adapt/iou@Ts``, ``adapt/frozen_iou@Ts``, ``adapt/offline_iou@Ts``: the live predictions of
  the drive's frames in the last ``adapt.window_s`` seconds before T;
* ``adapt/held_out_iou@Ts``: the adapting network as it stood at T on ``adapt.held_out_frames``
  frames of ``adapt.held_out_split``; ``adapt/frozen_held_out_iou``, ``adapt/offline_held_out_iou``;
* ``adapt/gap_closed`` = (adapted - frozen) / (offline - frozen) on the held-out frames at the
  end of the drive (with an offline checkpoint only);
* ``adapt/seconds_driven``, ``adapt/frames``, ``adapt/frames_labelled``, ``adapt/steps``, ...

Writes ``checkpoints/adapted.ckpt`` (a train-stage checkpoint, ``predict.checkpoint=`` takes it),
``adapt_curve.json`` (the curves) and ``figures/adapt_iou.png`` (IoU against driven time).
"""

from __future__ import annotations

import copy
import json
import logging
import time

import numpy as np

from trav.errors import DataError
from trav.io import atomic_write_text
from trav.metrics import confusion_metrics
from trav.stages.context import RunContext

log = logging.getLogger("trav.adapt")


def _plain(node) -> dict:
    from omegaconf import OmegaConf

    return OmegaConf.to_container(node, resolve=True)


def counts(prob: np.ndarray, gt: np.ndarray | None, threshold: float) -> np.ndarray:
    """(4,) float64 ``tp, fp, fn, tn`` of ``prob >= threshold`` against ``gt`` (255 ignored)."""
    if gt is None:
        return np.zeros(4)
    v = gt != 255
    p, y = prob[v] >= threshold, gt[v] == 1
    return np.array([np.sum(p & y), np.sum(p & ~y), np.sum(~p & y), np.sum(~p & ~y)], np.float64)


def iou(c: np.ndarray) -> float:
    return confusion_metrics(*(float(x) for x in c))["iou"]


def held_out_iou(predictor, frames) -> float:
    return iou(sum((counts(predictor(f.image, f.points, f.calib).prob, f.gt, predictor.threshold)
                    for f in frames), np.zeros(4)))


def build_learner(ctx: RunContext):
    """The learner (from ``adapt.checkpoint`` or from scratch) and the frozen start network."""
    from trav.deploy.online import OnlineLearner
    from trav.deploy.predictor import Predictor
    from trav.stages.label import build_labeler

    cfg, a = ctx.cfg, ctx.cfg.adapt
    kw = {"ring": int(a.ring), "replay": int(a.replay), "policy": str(a.policy),
          "batch_size": int(a.batch_size), "lr": float(a.lr), "weight_decay": float(a.weight_decay),
          "steps_per_s": float(a.steps_per_s),
          "labels_per_s": None if a.labels_per_s is None else float(a.labels_per_s),
          "max_backlog_s": float(a.max_backlog_s), "publish_every": int(a.publish_every),
          "horizon_s": None if a.horizon_s is None else float(a.horizon_s),
          "n_future": None if a.n_future is None else int(a.n_future),
          "frame_poses": False, "sparse_dilation": int(cfg.train.sparse_dilation)}
    labeler = build_labeler(ctx)
    loss_cfg = _plain(cfg.loss) if cfg.get("loss") is not None else None
    if a.checkpoint is not None:
        learner = OnlineLearner.from_checkpoint(a.checkpoint, labeler, device=str(a.device),
                                                seed=int(cfg.seed), **kw)
        frozen = Predictor.from_checkpoint(a.checkpoint, device=str(a.device),
                                           threshold=learner.predictor.threshold)
    else:
        learner = OnlineLearner.from_scratch(_plain(cfg.model), tuple(cfg.train.image_size), labeler,
                                             device=str(a.device), seed=int(cfg.seed), loss_cfg=loss_cfg, **kw)
        frozen = Predictor(copy.deepcopy(learner.predictor.model), learner.predictor.size,
                           threshold=learner.predictor.threshold, device=str(a.device))
    return learner, frozen


def offline_network(ctx: RunContext):
    """The ceiling: ``adapt.offline_checkpoint``, else the network this run's ``stages=[train]``
    trained (``stages=[label,train,adapt]``: this world's own labels), else ``None``."""
    from trav.deploy.predictor import Predictor

    a = ctx.cfg.adapt
    if a.offline_checkpoint is not None:
        return Predictor.from_checkpoint(a.offline_checkpoint, device=str(a.device),
                                         source="adapt.offline_checkpoint=PATH")
    path = ctx.state.get("checkpoint")
    if path is not None:
        return Predictor.from_checkpoint(path, device=str(a.device))
    if "module" in ctx.state:  # a smoke run writes no checkpoint
        return Predictor(copy.deepcopy(ctx.state["module"].model), tuple(ctx.cfg.train.image_size),
                         device=str(a.device))
    return None


def spread(sequences, n: int) -> list:
    """``n`` frames spread evenly over the sequences (all with ``n <= 0``), loaded."""
    keys = [(s, i) for s in sequences for i in range(len(s))]
    if n > 0 and len(keys) > n:
        keys = [keys[int(j)] for j in np.linspace(0, len(keys) - 1, n).round()]
    return [s[i] for s, i in keys]


def run_adapt(ctx: RunContext) -> dict[str, float]:

    a = ctx.cfg.adapt
    drive = ctx.dataset.sequences(str(a.split))
    held = spread(ctx.dataset.sequences(str(a.held_out_split)), int(a.held_out_frames))
    if not drive:
        raise DataError(f"adapt.split={a.split}: no sequences to drive")
    learner, frozen = build_learner(ctx)
    offline = offline_network(ctx)
    nets = {"frozen": frozen, "adapting": learner.predictor, **({"offline": offline} if offline else {})}
    if a.get("threshold") is not None:  # one decision threshold for the three networks compared
        for p in nets.values():
            p.threshold = float(a.threshold)
    thr = learner.predictor.threshold
    s0 = learner.summary()  # a restarted learner's counters go on: report this drive's
    # the stream: (drive seconds, sequence, frame index), sequences back to back
    events, offset = [], 0.0
    for seq in drive:
        t0 = float(seq.timestamps[0]) if len(seq) else 0.0
        dt = float(np.median(np.diff(seq.timestamps))) if len(seq) > 1 else 0.5
        events += [(offset + float(t) - t0, seq, i) for i, t in enumerate(seq.timestamps)]
        offset = events[-1][0] + dt if events else offset
    events = ctx.limit(events, per_batch=int(a.batch_size))
    report = sorted(float(t) for t in a.report_at_s)
    eval_at = sorted(set(np.arange(0.0, events[-1][0] + 1e-9, float(a.eval_every_s)).round(6).tolist()) | set(report))
    live: dict[str, list[tuple[float, np.ndarray]]] = {n: [] for n in nets}
    curve: list[tuple[float, float, float]] = []  # (drive s, held-out IoU, steps)
    fixed = {n: held_out_iou(p, held) for n, p in nets.items() if n != "adapting"} if held else {}
    realtime = bool(a.realtime)
    if realtime:
        learner.start()
    wall0, paused, pose_k, cur = time.perf_counter(), 0.0, 0, None
    t_start = time.perf_counter()
    try:
        for tau, seq, i in events:
            if seq is not cur:  # a new drive: its odometry from the start
                if cur is not None:
                    _finish_sequence(learner, cur, pose_k)
                cur, pose_k = seq, 0
            if realtime:  # deliver at the camera's rate
                wait = wall0 + paused + tau - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
            t = float(seq.timestamps[i])
            traj = seq.trajectory
            while traj is not None and pose_k < len(traj.times) and traj.times[pose_k] <= t:
                learner.push_pose(traj.times[pose_k], traj.poses[pose_k])
                pose_k += 1
            frame = seq[i]
            for n, p in nets.items():  # the live prediction, before the frame can train anything
                live[n].append((tau, counts(p(frame.image, frame.points, frame.calib).prob, frame.gt, p.threshold)))
            learner.push(frame)
            if not realtime:
                learner.step()
            while eval_at and eval_at[0] <= tau + 1e-9:
                t_eval = time.perf_counter()
                eval_at.pop(0)
                if held:
                    curve.append((tau, held_out_iou(learner.predictor, held), float(learner.step_count)))
                paused += time.perf_counter() - t_eval  # scoring is not drive time
        if cur is not None:
            _finish_sequence(learner, cur, pose_k)
    finally:
        if realtime:
            learner.stop()
    learner.publish()
    wall = time.perf_counter() - t_start - paused
    driven = events[-1][0]
    end_iou = held_out_iou(learner.predictor, held) if held else None
    out = _metrics(live, curve, fixed, report, float(a.window_s), driven, end_iou)
    s = learner.summary()
    s = {k: v - s0.get(k, 0.0) if k in ("steps", "handovers", "frames_labelled", "frames_pushed")
         or k.startswith("skipped/") else v for k, v in s.items()}
    out.update({"adapt/seconds_driven": driven, "adapt/frames": float(len(events)),
                "adapt/frames_labelled": s.get("frames_labelled", 0.0), "adapt/steps": s["steps"],
                "adapt/steps_budget": float(a.steps_per_s) * driven, "adapt/handovers": s.get("handovers", 0.0),
                "adapt/evicted_unlabelled": s["evicted_unlabelled"], "adapt/threshold": float(thr),
                "adapt/frames_skipped": float(sum(v for k, v in s.items() if k.startswith("skipped/"))),
                "adapt/start_step": s0["steps"]})
    if "label_lag_s" in s:
        out["adapt/label_lag_s"] = s["label_lag_s"]
    if realtime:
        out["adapt/wall_seconds"] = wall
    ckpt = learner.save(ctx.out_dir / "checkpoints" / "adapted.ckpt")
    atomic_write_text(ctx.out_dir / "adapt_curve.json", json.dumps({
        "threshold": thr, "held_out": {"curve": curve, **fixed},
        "live": {n: [(t, c.tolist()) for t, c in v] for n, v in live.items()}}, indent=1))
    if bool(a.figure):
        adapt_figure(live, curve, fixed, float(a.window_s), ctx.figures_dir / "adapt_iou.png")
    log.info("adapted over %.0f s of drive (%d steps, %d frames labelled): %s", driven, int(s["steps"]),
             int(s.get("frames_labelled", 0)), ckpt)
    if not s["steps"]:  # e.g. a drive shorter than the labeler's look-ahead: labels only at its end
        log.warning("no training step ran: %d frames were labelled, %s; the adapted network is the "
                    "starting one. Drive longer than the labeler's look-ahead (labeler.horizon_s or "
                    "dataset.footprint.horizon_s shortens it) or raise adapt.steps_per_s",
                    int(s.get("frames_labelled", 0)),
                    "the last when the drive ended" if s.get("frames_labelled") else "none")
    return out


def _finish_sequence(learner, seq, pose_k: int) -> None:
    """After a drive's last frame its remaining odometry arrives (the robot drives on) and the
    drive ends: its last frames are labelled with the poses there are, as offline."""
    traj = seq.trajectory
    while traj is not None and pose_k < len(traj.times):
        learner.push_pose(traj.times[pose_k], traj.poses[pose_k])
        pose_k += 1
    learner.end_of_stream()
    learner.step(0)  # labels only (the labeler lock keeps it from racing a running worker)


def window_iou(rows: list[tuple[float, np.ndarray]], t: float, window: float) -> float | None:
    c = [cc for tau, cc in rows if t - window < tau <= t + 1e-9]
    return iou(sum(c, np.zeros(4))) if c else None


def _metrics(live, curve, fixed, report, window, driven, end_iou) -> dict[str, float]:
    out: dict[str, float] = {}
    short = [t for t in report if t > driven + 1e-9]
    if short:
        log.warning("the drive is %.1f s long: adapt/iou@%s not reported (adapt.report_at_s)", driven,
                    ",".join(f"{t:g}s" for t in short))
    for t in report:
        if t > driven + 1e-9:
            continue
        tag = f"{t:g}s"
        for n, rows in live.items():
            v = window_iou(rows, t, window)
            if v is not None:
                out[f"adapt/iou@{tag}" if n == "adapting" else f"adapt/{n}_iou@{tag}"] = v
        at = [c for c in curve if c[0] >= t - 1e-9]
        if at:
            out[f"adapt/held_out_iou@{tag}"] = at[0][1]
    for n, v in fixed.items():
        out[f"adapt/{n}_held_out_iou"] = v
    if end_iou is not None:
        out["adapt/held_out_iou"] = end_iou
        if "offline" in fixed and fixed["offline"] - fixed["frozen"] > 1e-6:
            out["adapt/gap_closed"] = (end_iou - fixed["frozen"]) / (fixed["offline"] - fixed["frozen"])
    return out


def adapt_figure(live, curve, fixed, window, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trav.viz import save_figure

    colours = {"frozen": "tab:grey", "adapting": "tab:green", "offline": "tab:blue"}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), layout="constrained")
    for n, rows in live.items():
        ts = [t for t, _ in rows]
        axes[0].plot(ts, [window_iou(rows, t, window) for t in ts], label=n, color=colours[n])
    axes[0].set_title(f"the drive, live (IoU over the last {window:g} s)")
    if curve:
        axes[1].plot([c[0] for c in curve], [c[1] for c in curve], "o-", label="adapting", color=colours["adapting"])
        for n, v in fixed.items():
            axes[1].axhline(v, label=n, color=colours[n], ls="--")
    axes[1].set_title("held-out frames of the same world")
    for ax in axes:
        ax.set_xlabel("driven time (s)")
        ax.set_ylabel("IoU (traversable)")
        ax.set_ylim(0, 1)
        ax.legend()
    save_figure(fig, path)
