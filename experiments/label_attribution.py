"""Which step of a labeler's pipeline loses a traversable pixel, or adds an obstacle pixel?

``python -m experiments.label_attribution RUN_OR_SWEEP_DIR [--frames N] [--split train]``

For each run dir (a ``trav.run`` output with ``config.yaml``; a sweep dir: each of its runs,
e.g. Table I's ``labeler=evaa,ralcf,ours``), the run's labeler is rebuilt from its config and
relabels up to ``--frames`` frames of the split (spread over it), in memory, and every pixel the
label gets wrong (a GT-traversable pixel labelled 0: "lost"; a GT-obstacle pixel labelled 1:
"added") is attributed to one step of that labeler's pipeline, from the label's debug dict.
Each labeler has its own step list (:data:`LABELER_STEPS`); a labeler without one is refused
(in a sweep: that run is skipped with a message, the others are attributed).

``labeler=ours``: the paper's pipeline (Sec. III-A), in its order:

===============  ==========================================================================
step             a pixel is "in" after this step when ...
===============  ==========================================================================
``sam_fp``       it lies in the footprint-prompted SAM mask (the highest-scored candidate)
``sim``          it lies in the similarity mask (M_DINO)
``m_sem``        it lies in M_sem (the paper's rule combining the two)
``p_pos``        its region (a connected component of the class image) holds a P+ prompt
``p_neg``        its region holds a P+ prompt and no P- prompt
``final_sam``    it lies in any candidate of the final (refined-prompt) SAM call
``retrieval``    it lies in the retrieved candidate (the label)
===============  ==========================================================================

A GT-traversable pixel the label misses is attributed to the step right after the last step
at which it was still in: the step that lost it for good (``sam_fp`` when it was never in). A
GT-obstacle pixel the label includes, to the step right after the last step at which it was
still out: the step that added it for good (``sam_fp`` when it was never out). Without refined
prompts (``ablation=wo_rp``) the final call is the footprint call, so its steps ``p_pos`` /
``p_neg`` still describe the prompts it would have had.

``labeler=ralcf`` (:mod:`trav.labelers.ralcf`): its camera and LiDAR streams run in parallel
and are fused by their mean, then a dense CRF makes the label, so the steps are not a
sequence: a wrong pixel goes to the stream(s) that voted for the wrong side, or to the CRF when
the fused score was on the right side. A stream "calls a pixel traversable" when its score
is > 0.5 (the label's own threshold); where nothing interpolates, the LiDAR score is NaN and
the fused score is the camera's alone. ``fused`` is the debug dict's fused score, NaN read as 0
(what the CRF is given). "Wrong side": <= 0.5 for a lost pixel (GT 1, label 0), > 0.5 for an
added one (GT 0, label 1). In this order, the first that holds:

===============  ==========================================================================
step             a wrong pixel goes here when ...
===============  ==========================================================================
``crf``          the fused score was on the right side: the CRF removed / added it
``no_lidar``     the LiDAR has no score there (NaN) and the camera, alone, was on the wrong
                 side (the blind zone near the robot, rows above the interpolation's reach)
``both``         both streams were on the wrong side
``camera``       only the camera was (the LiDAR was right, and was outvoted in the mean)
``lidar``        only the LiDAR was (the camera was right, and was outvoted)
``fusion``       no stream was, yet the fused score is on the wrong side: it does not follow
                 from the streams (empty with RALCF's mean; a check that shows a debug dict
                 or a fusion rule that disagrees)
===============  ==========================================================================

``labeler=evaa`` (:mod:`trav.labelers.evaa`): one step, ``sam_fp`` (the footprint-prompted
SAM mask, the highest-scored candidate, is the label), so every wrong pixel is ``sam_fp``.

Writes ``<run>/attribution/attribution.md`` (a table per class: the share of its pixels lost
or added by each of the labeler's steps) and ``<run>/attribution/attr_<frame>.png`` (the image;
wrong pixels coloured by step). It relabels, so it takes the labeler's time per frame (no store
is read or written).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

log = logging.getLogger("experiments.label_attribution")

STEPS = ("sam_fp", "sim", "m_sem", "p_pos", "p_neg", "final_sam", "retrieval")  # labeler=ours
RALCF_STEPS = ("camera", "lidar", "both", "no_lidar", "fusion", "crf")
EVAA_STEPS = ("sam_fp",)
LABELER_STEPS = {"ours": STEPS, "ralcf": RALCF_STEPS, "evaa": EVAA_STEPS}
COLOURS = {"sam_fp": (230, 25, 75), "sim": (245, 130, 48), "m_sem": (255, 225, 25), "p_pos": (60, 180, 75),
           "p_neg": (0, 130, 200), "final_sam": (145, 30, 180), "retrieval": (240, 50, 230),
           "camera": (245, 130, 48), "lidar": (0, 130, 200), "both": (230, 25, 75), "no_lidar": (70, 240, 240),
           "fusion": (255, 225, 25), "crf": (60, 180, 75)}


class NotAttributed(Exception):
    """The run's labeler has no step list here (:data:`LABELER_STEPS`)."""


def _regions(classes: np.ndarray | None, gt: np.ndarray) -> np.ndarray:
    from trav.vision.oracle import class_regions

    return class_regions(classes if classes is not None else gt.astype(np.int32))[0]


def _region_has(regions: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixel's region holds at least one of the points ``uv`` (K, 2)."""
    from trav.geometry.projection import pixel_lookup

    if len(uv) == 0:
        return np.zeros(regions.shape, bool)
    return np.isin(regions, np.unique(pixel_lookup(regions, uv)))


def step_masks(debug: dict, regions: np.ndarray) -> np.ndarray:
    """(7, H, W) bool: per :data:`STEPS`, whether each pixel is "in" after that step (module
    docstring), from an ``ours`` label's debug dict (``sam_fp_mask``, ``sim_mask``,
    ``sem_mask``, ``pos_prompts``, ``neg_prompts``, ``candidates``, ``chosen``)."""
    cands = np.asarray(debug["candidates"], bool)
    has_pos = _region_has(regions, np.asarray(debug["pos_prompts"]).reshape(-1, 2))
    has_neg = _region_has(regions, np.asarray(debug["neg_prompts"]).reshape(-1, 2))
    return np.stack([
        np.asarray(debug["sam_fp_mask"], bool),
        np.asarray(debug["sim_mask"], bool),
        np.asarray(debug["sem_mask"], bool),
        has_pos,
        has_pos & ~has_neg,  # a negative takes out what the positives brought in
        cands.any(axis=0),
        cands[int(debug["chosen"])],
    ])


def attribute(gt: np.ndarray, label: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """(H, W) int8 per pixel: the index in :data:`STEPS` of the step that lost (GT 1, label
    0) or added (GT 0, label 1) it for good, -1 where the label is right or GT is 255.

    Args:
        gt: (H, W) uint8 1 / 0 / 255. label: (H, W) uint8 1 / 0. inside: :func:`step_masks`.
    """
    n = len(inside)
    wrong_in = (gt == 1) & (label == 0)   # missed: the step after the last step it was in
    wrong_out = (gt == 0) & (label == 1)  # added: the step after the last step it was out
    idx = np.arange(n)[:, None, None]
    last_in = np.where(inside, idx, -1).max(axis=0)
    last_out = np.where(~inside, idx, -1).max(axis=0)
    out = np.full(gt.shape, -1, np.int8)
    out[wrong_in] = np.minimum(last_in[wrong_in] + 1, n - 1)
    out[wrong_out] = np.minimum(last_out[wrong_out] + 1, n - 1)
    return out


def ralcf_attribute(gt: np.ndarray, label: np.ndarray, debug: dict) -> np.ndarray:
    """(H, W) int8 per pixel: the index in :data:`RALCF_STEPS` of the step a wrong pixel of a
    ``ralcf`` label is attributed to (module docstring), -1 where the label is right or GT is
    255. ``debug``: the label's ``camera_score``, ``lidar_score`` (NaN: none) and ``fused``."""
    cam = np.asarray(debug["camera_score"], np.float32) > 0.5
    lidar = np.asarray(debug["lidar_score"], np.float32)
    has_lidar = np.isfinite(lidar)
    lid = lidar > 0.5
    fused = np.nan_to_num(np.asarray(debug["fused"], np.float32), nan=0.0) > 0.5
    lost = (gt == 1) & (label == 0)
    added = (gt == 0) & (label == 1)
    # per pixel, whether each score was on the label's (wrong) side
    cam_wrong = np.where(lost, ~cam, cam)
    lid_wrong = has_lidar & np.where(lost, ~lid, lid)
    fused_wrong = np.where(lost, ~fused, fused)
    order = ("crf", "no_lidar", "both", "camera", "lidar")
    step = np.select([~fused_wrong, ~has_lidar & cam_wrong, cam_wrong & lid_wrong, cam_wrong, lid_wrong],
                     [RALCF_STEPS.index(s) for s in order], RALCF_STEPS.index("fusion"))
    return np.where(lost | added, step, -1).astype(np.int8)


def attribute_label(name: str, gt: np.ndarray, label: np.ndarray, debug: dict,
                    pixel_classes: np.ndarray | None = None) -> np.ndarray:
    """(H, W) int8: the attribution of labeler ``name``'s label (indices in
    ``LABELER_STEPS[name]``; -1: right or ignored)."""
    if name == "ours":
        return attribute(gt, label, step_masks(debug, _regions(pixel_classes, gt)))
    if name == "ralcf":
        return ralcf_attribute(gt, label, debug)
    if name == "evaa":  # the label is the chosen candidate: every wrong pixel is sam_fp's
        return attribute(gt, label, np.asarray(debug["candidates"], bool)[int(debug["chosen"])][None])
    raise NotAttributed(f"labeler={name}: no step list (attributed: {', '.join(LABELER_STEPS)})")


def class_table(records: list[tuple[np.ndarray, np.ndarray, np.ndarray]], names: dict[int, str],
                steps: tuple[str, ...] = STEPS) -> str:
    """Markdown: per class, its pixels (GT not ignored), % lost or added by each of ``steps``
    (the labeler's step list; the attribution's values index it).

    ``records``: per frame ``(classes (H, W), gt (H, W), attribution (H, W))``."""
    rows = {}
    for classes, gt, att in records:
        for c in np.unique(classes):
            m = (classes == c) & (gt != 255)
            if not m.any():
                continue
            r = rows.setdefault(int(c), {"n": 0, "trav": 0, **{s: 0 for s in steps}})
            r["n"] += int(m.sum())
            r["trav"] += int((m & (gt == 1)).sum())
            for k, s in enumerate(steps):
                r[s] += int((m & (att == k)).sum())
    head = "| class | GT | pixels | wrong | " + " | ".join(steps) + " |"
    lines = [head, "|" + "---|" * (4 + len(steps))]
    for c, r in sorted(rows.items(), key=lambda kv: -kv[1]["n"]):
        kind = "traversable (lost)" if r["trav"] * 2 >= r["n"] else "obstacle (added)"
        wrong = sum(r[s] for s in steps)
        cells = [f"{100 * r[s] / r['n']:.1f}" if r[s] else "" for s in steps]
        lines.append(f"| {names.get(c, str(c))} | {kind} | {r['n']} | {100 * wrong / r['n']:.1f} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def figure(image: np.ndarray, att: np.ndarray, path: Path, title: str, steps: tuple[str, ...] = STEPS) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from trav.viz import save_figure

    over = image.astype(np.float32) * 0.45
    for k, s in enumerate(steps):
        over[att == k] = COLOURS[s]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.4))
    ax[0].imshow(image)
    ax[0].set_title("image")
    ax[1].imshow(over.astype(np.uint8))
    ax[1].set_title("wrong pixels by the step that lost / added them")
    for a in ax:
        a.axis("off")
    ax[1].legend(handles=[Patch(color=np.array(COLOURS[s]) / 255, label=s) for s in steps],
                 loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=7)
    fig.suptitle(title)
    save_figure(fig, path)


def relabel_spread(cfg, out: Path, frames: int, split: str):
    """Rebuild a run's labeler from its config ``cfg`` (``out``: the context's output dir) and
    relabel up to ``frames`` frames spread over ``split``, in memory (no store is read or
    written). Returns ``(class names {id: name}, iterator of (n, frame, LabelResult))``: ``n``
    the frame's place among the picks; frames without GT and skipped frames are left out."""
    from trav.labelers.base import SkipFrame
    from trav.stages.context import RunContext
    from trav.stages.label import build_labeler

    ctx = RunContext(cfg, out)
    labeler = build_labeler(ctx)
    seqs = ctx.dataset.sequences(split)
    index = [(k, i) for k, s in enumerate(seqs) for i in range(len(s))]
    picks = [index[j] for j in np.linspace(0, len(index) - 1, min(frames, len(index))).round().astype(int)]
    names = {int(k): str(v) for k, v in (seqs[0].meta.get("class_names") or {}).items()}

    def labelled():
        for n, (k, i) in enumerate(picks):
            frame = seqs[k][i]
            if frame.gt is None:
                continue
            try:
                yield n, frame, labeler.label(seqs[k], frame)
            except SkipFrame as e:
                log.info("%s skipped: %s", frame.key, e)

    return names, labelled()


def attribute_run(run_dir: Path, frames: int = 12, split: str = "train") -> Path:
    """Relabel ``frames`` frames of ``run_dir``'s config and write its attribution; returns
    the markdown file."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.load(run_dir / "config.yaml")
    name = str(cfg.labeler.name)
    if name not in LABELER_STEPS:
        raise NotAttributed(f"{run_dir}: labeler={name}: no step list for it (attributed: "
                            f"{', '.join(LABELER_STEPS)})")
    steps = LABELER_STEPS[name]
    out = run_dir / "attribution"
    out.mkdir(exist_ok=True)
    names, labelled = relabel_spread(cfg, out, frames, split)
    records = []
    for n, frame, res in labelled:
        classes = frame.pixel_classes if frame.pixel_classes is not None else frame.gt.astype(np.int32)
        att = attribute_label(name, frame.gt, res.dense, res.debug, frame.pixel_classes)
        records.append((classes, frame.gt, att))
        if n < 4:
            figure(frame.image, att, out / f"attr_{frame.key}.png", f"{run_dir.name} ({name}): {frame.key}", steps)
    # the backend the labeler's steps run on: features for RALCF, the segmenter for the others
    group = "features" if name == "ralcf" else "segmenter"
    backend = (cfg.get(group) or {}).get("name", "?")
    how = ("the stream(s) or the CRF that" if name == "ralcf" else "the step that")
    n_frames = f"{len(records)} frame" + ("" if len(records) == 1 else "s")
    md = (f"**Label attribution of labeler={name}**, {run_dir} ({group}={backend}, {n_frames} of "
          f"{split}): per class, % of its pixels that the label gets wrong, split by {how} lost "
          "(traversable classes) or added (obstacle classes) them (experiments/label_attribution.py).\n\n"
          + class_table(records, names, steps) + "\n")
    (out / "attribution.md").write_text(md)
    print(md)
    return out / "attribution.md"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.label_attribution", description=__doc__.split("\n\n")[0])
    ap.add_argument("path", type=Path, help="a run dir (config.yaml) or a sweep dir of runs")
    ap.add_argument("--frames", type=int, default=12, help="frames per run, spread over the split")
    ap.add_argument("--split", default="train", help="the split to relabel (the labeled one)")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    runs = [a.path] if (a.path / "config.yaml").is_file() else sorted(
        p.parent for p in a.path.rglob("config.yaml") if p.parent.name != ".hydra")
    if not runs:
        print(f"trav: error: {a.path}: no run dir (config.yaml) there", file=sys.stderr)
        return 1
    refused = 0
    for r in runs:
        try:
            attribute_run(r, a.frames, a.split)
        except NotAttributed as e:  # one run's labeler: the sweep's other runs still go
            print(f"trav: error: {e}", file=sys.stderr)
            refused += 1
    return 1 if refused else 0


if __name__ == "__main__":
    sys.exit(main())
