"""``stages=[label]``: label every frame of ``label.split`` into the label store.

Frames are split deterministically into ``label.num_shards`` shards (frame ``j`` of the
sorted frame list goes to shard ``j % num_shards``), so many processes or machines can label
one dataset: each runs ``label.shard=i label.num_shards=N`` and they share the store folder.
A rerun skips frames already done (and whose input files are unchanged); a killed run resumes
with nothing lost. A frame whose files cannot be read (a truncated scan, a corrupt image) is a
recorded skip (``data error: <file>: <problem>``), not the end of the run; ``manifest.json`` is
rewritten every ``label.manifest_every`` frames, so even a killed run leaves a true one.
"""

from __future__ import annotations

import inspect as pyinspect
import logging
import time
from pathlib import Path

from omegaconf import OmegaConf
from tqdm import tqdm

from trav.errors import ConfigError
from trav.io import DataError
from trav.labelers.base import Labeler, SkipFrame
from trav.labelers.store import DATA_ERROR, LabelStore
from trav.metrics import LabelMetricsAccumulator
from trav.registry import FEATURES, LABELERS, SEGMENTERS
from trav.stages.context import RunContext

log = logging.getLogger("trav.label")

# dataset config keys that cannot change a label (how fast or how visibly a world is made,
# which sequences a run takes), so they stay out of the store's hash
NON_LABEL_DATASET_KEYS = ("sequences", "split", "workers", "progress")


def _plain(node) -> dict:
    return OmegaConf.to_container(node, resolve=True) if node is not None else {}


def build_labeler(ctx: RunContext) -> Labeler:
    """Build ``cfg.labeler`` with the backends its constructor asks for (``segmenter``,
    ``features``) and the robot's ``footprint``."""
    cfg = ctx.cfg
    if cfg.get("labeler") is None:
        raise ConfigError(f"stages=[label] needs a labeler: labeler={{{','.join(LABELERS.names())}}}")
    params = pyinspect.signature(LABELERS.get(cfg.labeler.name)).parameters
    extra = {}
    if "segmenter" in params:
        if cfg.get("segmenter") is None:
            raise ConfigError(f"labeler {cfg.labeler.name} needs a segmenter: segmenter={{{','.join(SEGMENTERS.names())}}}")
        extra["segmenter"] = SEGMENTERS.build(cfg.segmenter)
    if "features" in params:
        if cfg.get("features") is None:
            raise ConfigError(f"labeler {cfg.labeler.name} needs features: features={{{','.join(FEATURES.names())}}}")
        extra["features"] = FEATURES.build(cfg.features)
    if "footprint" in params:
        extra["footprint"] = ctx.footprint()
    return LABELERS.build(cfg.labeler, **extra)


def label_store(ctx: RunContext) -> LabelStore:
    """The store for this run's dataset + labeler (+ backends) configuration."""
    cfg = ctx.cfg
    backends = {k: _plain(cfg.get(k)) for k in ("segmenter", "features") if cfg.get(k) is not None}
    ds = {k: v for k, v in _plain(cfg.dataset).items() if k not in NON_LABEL_DATASET_KEYS}
    return LabelStore.for_config(cfg.paths.labels_dir, ds, _plain(cfg.labeler), backends)


def shard_frames(keys: list[tuple[int, int]], shard: int, num_shards: int) -> list[tuple[int, int]]:
    if not 0 <= shard < num_shards:
        raise ConfigError(f"label.shard={shard} must lie in [0, label.num_shards={num_shards})")
    return [k for j, k in enumerate(keys) if j % num_shards == shard]


def run_label(ctx: RunContext) -> dict[str, float]:
    lcfg = ctx.cfg.label
    labeler = build_labeler(ctx)
    store = label_store(ctx)
    sequences = ctx.dataset.sequences(str(lcfg.split))
    todo = shard_frames([(k, i) for k, s in enumerate(sequences) for i in range(len(s))],
                        int(lcfg.shard), int(lcfg.num_shards))
    todo = ctx.limit(todo, per_batch=int((ctx.cfg.get("train") or {}).get("batch_size", 1)))  # smoke run: one batch
    (ctx.out_dir / "labels").mkdir(exist_ok=True)
    (ctx.out_dir / "labels" / "store.txt").write_text(str(store.root) + "\n")
    acc = LabelMetricsAccumulator()
    n_new, n_skip, n_bad, seconds = 0, 0, 0, 0.0
    statuses: list[str | None] = []
    figure_every = max(1, len(todo) // max(1, int(lcfg.figures))) if int(lcfg.figures) > 0 else 0
    manifest_every = max(1, int(lcfg.get("manifest_every", 20)))
    bar = tqdm(todo, desc=f"label {ctx.cfg.labeler.name}", unit="frame")
    try:
        for j, (k, i) in enumerate(bar):
            seq = sequences[k]
            key, fp = seq.key(i), seq.fingerprint(i)
            status = store.status(key, fp)
            frame = None
            if status is None or bool(lcfg.overwrite):
                try:  # reading the frame is inside the guard: one bad file skips one frame
                    frame = seq[i]
                    if len(frame.points) == 0:  # the readers keep such a frame for predict
                        raise DataError(f"{frame.sequence}/{frame.frame_id}: scan has no valid points "
                                        f"({frame.no_returns} records, all empty, zero or NaN no-returns)")
                    t0 = time.perf_counter()  # label/seconds_per_frame times the labeler only
                    # the robot's own body is never a label (255), whatever the labeler made of it
                    result = labeler.label(seq, frame).without_ego(frame.ego_mask)
                except SkipFrame as e:
                    store.skip(key, str(e), fp)
                    n_skip += 1
                    status = "skipped"
                except (DataError, OSError) as e:  # OSError: an unreadable file (permissions, I/O)
                    store.skip(key, f"{DATA_ERROR}: {e}", fp)
                    log.warning("frame %s skipped: %s", key, e)
                    n_skip, n_bad, status = n_skip + 1, n_bad + 1, "skipped"
                else:
                    seconds += time.perf_counter() - t0
                    store.save(key, result, fp)
                    n_new, status = n_new + 1, "ok"
                    bar.set_postfix(fps=f"{n_new / max(seconds, 1e-9):.2f}")
                    if figure_every and j % figure_every == 0:
                        from trav.stages.label_figures import label_figure

                        label_figure(frame, result, ctx.figures_dir / f"label_{key}.png",
                                     title=f"{ctx.cfg.labeler.name}: {key}",
                                     chosen_because=ctx.cfg.labeler.get("retrieval"))
            statuses.append(status)
            if status == "ok":
                _score_against_gt(acc, store, seq, i, frame)
            if (j + 1) % manifest_every == 0:
                store.write_manifest()
    finally:
        store.write_manifest()
    metrics = {f"label/{k}": v for k, v in acc.compute().items() if k in ("iou", "f1", "precision", "recall", "fpr", "fnr")} if acc.counts.sum() else {}
    skipped = store.skipped()
    metrics.update({  # over this run's frames (split and shard), not the whole store
        "label/frames_labelled": float(statuses.count("ok")),
        "label/frames_skipped": float(statuses.count("skipped")),
        "label/frames_data_error": float(sum(skipped.get(sequences[k].key(i), "").startswith(DATA_ERROR)
                                             for (k, i), st in zip(todo, statuses, strict=True) if st == "skipped")),
        "label/new_this_run": float(n_new),
    })
    if n_new:
        metrics["label/seconds_per_frame"] = seconds / n_new
    log.info("labels in %s (%d new, %d skipped, %d of them for bad input files; reasons in manifest.json)",
             store.root, n_new, n_skip, n_bad)
    return metrics


def _score_against_gt(acc: LabelMetricsAccumulator, store: LabelStore, seq, i: int, frame) -> None:
    """Table I: the stored label against the dataset's GT, where the frame has GT."""
    try:
        frame = frame if frame is not None else seq[i]
    except DataError as e:  # labelled earlier, unreadable now: say so, score the rest
        log.warning("frame %s not scored against GT: %s", seq.key(i), e)
        return
    if frame.gt is not None:
        acc.update(store.load(seq.key(i)).dense, frame.gt)


def store_root_of(run_dir: Path) -> Path:
    """The label store a finished run wrote into (``labels/store.txt``)."""
    return Path((run_dir / "labels" / "store.txt").read_text().strip())


