"""``stages=[eval]``: the trained network on the test split's GT (paper Tables II/IV).

Metrics at the best-F1 threshold (``trav.metrics``): ``eval/iou``, ``eval/fpr``,
``eval/fnr``, ``eval/ap``, ``eval/f1``, ``eval/precision``, ``eval/recall`` (+ the threshold);
``eval_table.md`` holds them as a Table II-style row, and ``figures/eval_<frame>.png`` show
prediction beside GT (the paper's Fig. 5 style). Where the frames have per-pixel semantic
classes and the dataset an ontology (``eval.per_class``), ``eval_classes.md`` and
``eval/class/<name>`` give each class's share of pixels predicted traversable at the same
threshold: per-class recall for traversable classes, per-class FPR for the others.
The best-F1 threshold is also stored in the evaluated checkpoint (``trav_eval``), where
``trav.deploy.predictor.Predictor`` and ``stages=[predict]`` take it as their default.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from trav.datasets.datamodule import TravDataModule
from trav.errors import DataError, DataNotFoundError
from trav.io import atomic_write_text
from trav.metrics import BestF1Accumulator, ClassRateAccumulator
from trav.stages.context import RunContext

log = logging.getLogger("trav.eval")

TABLE_KEYS = ("iou", "fpr", "fnr", "ap", "f1", "precision", "recall")


def checkpoint_path(ctx: RunContext) -> Path | None:
    """The checkpoint file the evaluated network lives in, where there is one."""
    if ctx.cfg.eval.checkpoint is not None:
        return Path(ctx.cfg.eval.checkpoint)
    path = ctx.state.get("checkpoint") or ctx.out_dir / "checkpoints" / "last.ckpt"
    return Path(path) if Path(path).is_file() else None


def load_module(ctx: RunContext):
    from trav.models.module import TravLightningModule

    ckpt = ctx.cfg.eval.checkpoint
    if ckpt is None and "module" in ctx.state:
        return ctx.state["module"]
    path = Path(ckpt) if ckpt is not None else ctx.out_dir / "checkpoints" / "last.ckpt"
    if not path.is_file():
        raise DataNotFoundError(f"{path}: no checkpoint to evaluate; run stages=[...,train,eval] or set eval.checkpoint=PATH")
    return TravLightningModule.load_from_checkpoint(str(path), map_location="cpu")


def eval_figure(image: np.ndarray, gt: np.ndarray, prob: np.ndarray, threshold: float, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trav.viz import overlay_gt, save_figure

    pred = np.where(gt == 255, 255, (prob >= threshold).astype(np.uint8))
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.2))
    axes[0].imshow(image)
    axes[0].set_title("image")
    axes[1].imshow(overlay_gt(image, gt))
    axes[1].set_title("ground truth")
    im = axes[2].imshow(prob, vmin=0, vmax=1, cmap="RdYlGn")
    axes[2].set_title("traversability probability")
    fig.colorbar(im, ax=axes[2], fraction=0.046)
    axes[3].imshow(overlay_gt(image, pred))
    axes[3].set_title(f"prediction at best-F1 threshold {threshold:.2f}")
    for a in axes:
        a.axis("off")
    fig.suptitle(title)
    save_figure(fig, path)


def format_table(rows: dict[str, dict[str, float]]) -> str:
    """Markdown table (percent, as the paper prints them): one row per method."""
    head = "| method | " + " | ".join(k.upper() if k in ("iou", "fpr", "fnr", "ap") else k.capitalize() for k in TABLE_KEYS) + " |"
    lines = [head, "|" + "---|" * (len(TABLE_KEYS) + 1)]
    for name, m in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{100 * m[k]:.1f}" for k in TABLE_KEYS) + " |")
    return "\n".join(lines)


def _classes_at(ds, j: int, shape: tuple[int, int]) -> np.ndarray | None:
    """Frame ``j``'s pixel classes (H0, W0) int, resampled by nearest neighbour to ``shape``
    (the eval resolution, as the datamodule resizes the GT), or None where it has none."""
    k, i = ds.index[j]
    classes = ds.sequences[k][i].pixel_classes
    if classes is None:
        return None
    H0, W0 = classes.shape
    ys = np.minimum((np.arange(shape[0]) * H0 / shape[0]).astype(np.int64), H0 - 1)
    xs = np.minimum((np.arange(shape[1]) * W0 / shape[1]).astype(np.int64), W0 - 1)
    return classes[np.ix_(ys, xs)]


def class_rows(rates: dict[int, tuple[float, int]], cmap) -> list[tuple[str, str, int, float]]:
    """(class name, GT label, pixels, share predicted traversable) per class; ignore classes
    (and ids outside the ontology) are left out."""
    rows = []
    for c, (rate, n) in rates.items():
        label = int(cmap.lut[c]) if 0 <= c < len(cmap.lut) else 255
        if label == 255:
            continue
        rows.append((cmap.names.get(c, str(c)), "traversable" if label == 1 else "not", n, rate))
    return sorted(rows, key=lambda r: (r[1] != "traversable", -r[2]))


def format_class_table(rows: list[tuple[str, str, int, float]], threshold: float, min_pixels: int = 0) -> str:
    """Markdown: one row per class (name, GT kind, pixel count, share predicted traversable);
    a class with fewer than ``min_pixels`` evaluated pixels is marked too few to judge."""
    lines = [f"Per class at the best-F1 threshold {threshold:.3f}: % of the class's pixels predicted "
             "traversable (recall for traversable classes, FPR for the others). pixels: the class's "
             f"evaluated pixels at eval.image_size; under {min_pixels} (eval.min_class_pixels) the share is "
             "too noisy to judge.", "",
             "| class | GT | pixels | % predicted traversable | note |", "|---|---|---:|---:|---|"]
    lines += [f"| {n} | {g} | {px} | {100 * r:.1f} | {'too few pixels to judge' if px < min_pixels else ''} |"
              for n, g, px, r in rows]
    return "\n".join(lines) + "\n"


def run_eval(ctx: RunContext) -> dict[str, float]:
    from trav.models.image_encoder import image_normalization

    cfg, ecfg = ctx.cfg, ctx.cfg.eval
    module = load_module(ctx)
    module.eval()
    backbone = module.hparams.model_cfg["image_encoder"]["backbone"]
    mean, std = image_normalization(backbone)
    dm = TravDataModule([], ctx.dataset.sequences(str(ecfg.split)), None, batch_size=int(ecfg.batch_size),
                        frames_kwargs={"image_size": list(ecfg.image_size), "mean": mean, "std": std})
    ds, loader = dm.test_set, dm.test_dataloader()
    acc = BestF1Accumulator(bins=int(ecfg.bins))
    cmap = getattr(ctx.dataset, "class_map", None) if ecfg.get("per_class", True) else None
    per_class = ClassRateAccumulator(bins=int(ecfg.bins)) if cmap is not None else None
    keep: list[tuple[int, np.ndarray, np.ndarray]] = []
    n_fig = int(ecfg.figures)
    fig_at = set(np.linspace(0, len(ds) - 1, min(n_fig, len(ds))).round().astype(int).tolist()) if n_fig > 0 and len(ds) else set()
    j = 0
    with torch.inference_mode():
        for batch in tqdm(ctx.limit(loader), desc="eval", unit="batch", total=ctx.fast_dev_run or len(loader)):
            prob = torch.sigmoid(module._logits(batch))[:, 0].numpy()
            gt = batch["gt"].numpy()
            for b in range(len(prob)):
                if bool(batch["valid_gt"][b]):
                    acc.update(prob[b], gt[b])
                    if per_class is not None:
                        classes = _classes_at(ds, j, prob[b].shape)
                        if classes is not None:
                            per_class.update(prob[b], classes)
                if j in fig_at:
                    keep.append((j, prob[b], gt[b]))
                j += 1
    if acc.pos.sum() + acc.neg.sum() == 0:
        raise DataError(f"the {ecfg.split} split has no ground truth to evaluate against")
    m = acc.compute()
    import cv2

    for jj, prob, gt in keep:
        k, i = ds.index[jj]
        frame = ds.sequences[k][i]
        image = cv2.resize(frame.image, tuple(ds.size), interpolation=cv2.INTER_AREA)
        eval_figure(image, gt, prob, m["threshold"], ctx.figures_dir / f"eval_{frame.key}.png",
                    f"{cfg.model.name} / {cfg.loss.name}: {frame.key}")
    name = f"{cfg.model.name}+{cfg.loss.name}"
    atomic_write_text(ctx.out_dir / "eval_table.md", format_table({name: m}) + "\n")
    out = {f"eval/{k}": float(m[k]) for k in (*TABLE_KEYS, "threshold")}
    if per_class is not None and per_class.hist:
        rows = class_rows(per_class.rates(m["threshold"]), cmap)
        table = format_class_table(rows, m["threshold"], int(ecfg.get("min_class_pixels", 0)))
        atomic_write_text(ctx.out_dir / "eval_classes.md", table)
        out.update({f"eval/class/{r[0]}": r[3] for r in rows})
    out["eval/frames"] = float(j)
    ckpt = checkpoint_path(ctx)
    if ckpt is not None:  # the predictor's default decision threshold (trav.deploy)
        from trav.deploy.checkpoint import store_eval_threshold

        store_eval_threshold(ckpt, m["threshold"], f1=m["f1"], split=str(ecfg.split))
    return out
