"""``stages=[predict]``: a trained network over a drive, with or without GT or poses.

Runs :class:`trav.deploy.predictor.Predictor` (``predict.checkpoint=PATH``; default this run's
trained network) over ``predict.split`` (or ``dataset.sequences=[...]``) and writes

* ``predictions/<seq>/<frame_id>.png``: uint8 ``round(probability x 255)`` at the camera's
  resolution. Unlike label and GT images, 255 here is probability 1, never "ignore";
* ``figures/predict_<seq>_<frame_id>.png`` for ``predict.figures`` frames per sequence:
  image | probability heat map with a colour bar | overlay thresholded at ``predict.threshold``
  (default: the best-F1 threshold the eval stage stored in the checkpoint, else 0.5);
* ``predictions/<seq>.mp4``: the drive's overlays (OpenCV ``VideoWriter``, ``mp4v``;
  ``predict.video=false`` turns it off);
* metrics ``predict/frames``, ``predict/fps`` and ``predict/ms_per_frame`` (the predictor's
  call per frame, end to end: LiDAR input, resizes, network; not the disk; mean over the
  frames after the first, which allocates the buffers), ``predict/threshold``
  and ``predict/frames_without_points`` (frames whose scan had no point in view: they are
  still predicted, with an empty LiDAR input).

The predictor is left in ``ctx.state["predictor"]`` for a later stage (the map).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from trav.data import Sequence
from trav.errors import DataNotFoundError
from trav.io import write_png
from trav.stages.context import RunContext

log = logging.getLogger("trav.predict")


def build_predictor(ctx: RunContext):
    """The run's predictor: ``predict.checkpoint``, else this run's checkpoint file (which the
    eval stage may have given a threshold), else the in-memory network of ``stages=[train]``."""
    from trav.deploy.predictor import Predictor

    pcfg = ctx.cfg.predict
    thr = None if pcfg.get("threshold") is None else float(pcfg.threshold)
    kw = {"device": str(pcfg.device), "precision": str(pcfg.precision), "threshold": thr}
    if pcfg.checkpoint is not None:
        return Predictor.from_checkpoint(pcfg.checkpoint, **kw)
    path = ctx.state.get("checkpoint") or ctx.out_dir / "checkpoints" / "last.ckpt"
    if Path(path).is_file():
        return Predictor.from_checkpoint(path, **kw)
    if "module" in ctx.state:  # e.g. trainer.fast_dev_run: no checkpoint file
        thr = thr if thr is not None else float(ctx.metrics.get("eval/threshold", 0.5))
        return Predictor(ctx.state["module"].model, tuple(ctx.cfg.train.image_size), threshold=thr,
                         device=kw["device"], precision=kw["precision"])
    raise DataNotFoundError(f"{path}: no checkpoint to predict with; run stages=[...,train,predict] "
                            "or set predict.checkpoint=PATH")


def predict_sequences(ctx: RunContext, split: str) -> list[Sequence]:
    """``split``'s sequences; a dataset that defines no splits (a folder drive without
    splits.yaml) gives all of its sequences."""
    ds = ctx.dataset
    if split != "all" and ds.sequences_override is None and not ds.split:
        log.info("dataset %s defines no splits: predicting all its sequences", ds.root)
        split = "all"
    return ds.sequences(split)


def overlay(image: np.ndarray, prob: np.ndarray, threshold: float) -> np.ndarray:
    """(H, W, 3) uint8 RGB with traversable (prob >= threshold) green, the rest red."""
    from trav.viz import overlay_gt

    return overlay_gt(image, (prob >= threshold).astype(np.uint8))


def predict_figure(image: np.ndarray, prob: np.ndarray, threshold: float, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trav.viz import save_figure

    H, W = prob.shape
    fig, axes = plt.subplots(1, 3, figsize=(15, 15 * H / W / 3 + 0.8), layout="constrained")
    axes[0].imshow(image)
    axes[0].set_title("image")
    im = axes[1].imshow(prob, vmin=0, vmax=1, cmap="RdYlGn")
    axes[1].set_title("traversability probability")
    fig.colorbar(im, ax=axes[1], fraction=0.04, pad=0.02)
    axes[2].imshow(overlay(image, prob, threshold))
    axes[2].set_title(f"green: traversable (probability >= {threshold:.2f}), red: not")
    for a in axes:
        a.axis("off")
    fig.suptitle(title)
    save_figure(fig, path)


def _video(path: Path, seq: Sequence, size: tuple[int, int]):
    """A ``VideoWriter`` at the drive's frame rate (median frame interval; 10 Hz if unknown)."""
    dt = np.diff(seq.timestamps)
    dt = dt[dt > 0]
    fps = float(np.clip(1.0 / np.median(dt), 1, 60)) if len(dt) else 10.0
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
    if not w.isOpened():
        raise RuntimeError(f"{path}: OpenCV cannot write mp4 here; set predict.video=false")
    return w


def run_predict(ctx: RunContext) -> dict[str, float]:
    pcfg = ctx.cfg.predict
    predictor = build_predictor(ctx)
    ctx.state["predictor"] = predictor
    thr = predictor.threshold
    sequences = predict_sequences(ctx, str(pcfg.split))
    out_root = ctx.out_dir / "predictions"
    n_frames, empty, times = 0, 0, []
    max_w = int(pcfg.video_max_width)
    total = sum(len(s) for s in sequences)
    bar = tqdm(total=total, desc="predict", unit="frame")
    for seq in sequences:
        d = out_root / seq.name
        d.mkdir(parents=True, exist_ok=True)
        n_fig = min(int(pcfg.figures), len(seq))
        fig_at = set(np.linspace(0, len(seq) - 1, n_fig).round().astype(int).tolist()) if n_fig > 0 else set()
        writer = None
        for frame in seq:
            t0 = time.perf_counter()
            pred = predictor(frame.image, frame.points, frame.calib)
            times.append(time.perf_counter() - t0)
            n_frames += 1
            empty += pred.points_in_view == 0
            # checked and atomic: a failed write (disk full, a folder in the way) stops the run
            write_png(d / f"{frame.frame_id}.png", np.rint(pred.prob * 255).astype(np.uint8))
            if frame.index in fig_at:
                predict_figure(frame.image, pred.prob, thr, ctx.figures_dir / f"predict_{frame.key}.png",
                               f"{seq.name} / {frame.frame_id}")
            if pcfg.video:
                ov = overlay(frame.image, pred.prob, thr)
                H, W = ov.shape[:2]
                if W > max_w:
                    ov = cv2.resize(ov, (max_w, round(H * max_w / W)), interpolation=cv2.INTER_AREA)
                if writer is None:
                    writer = _video(out_root / f"{seq.name}.mp4", seq, ov.shape[1::-1])
                writer.write(np.ascontiguousarray(ov[..., ::-1]))
            bar.update(1)
        if writer is not None:
            writer.release()
    bar.close()
    if empty:
        log.warning("%d of %d frames had no scan point in view (predicted from the image alone)",
                    empty, n_frames)
    # the first call allocates the buffers and warms the kernels up: not what a robot sees
    ms = 1000.0 * float(np.mean(times[1:] if len(times) > 1 else times or [0.0]))
    return {"predict/frames": float(n_frames), "predict/frames_without_points": float(empty),
            "predict/ms_per_frame": ms, "predict/fps": 1000.0 / ms if ms > 0 else 0.0,
            "predict/threshold": float(thr)}
