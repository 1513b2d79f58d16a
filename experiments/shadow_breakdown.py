"""Predictions in and out of cast shadows, from finished sweeps on a synthetic world with
``dataset.shadows`` (``dataset=synthetic_hard``).

``python -m experiments.shadow_breakdown SWEEP_DIR [--out FILE]``

Shadows are no class, so ``eval_classes.md`` cannot say how a network does in them. For
every evaluated run this reloads its checkpoint, predicts the test split again and scores it
against the test frames' direct-sunlight map (``trav.datasets.synthetic.shadows.sun_map``,
recomputed from the world's parameters): % predicted traversable at the run's own best-F1
threshold, for traversable ground and for obstacles, each lit (sun >= 0.5) and in shadow
(< 0.5), per test sequence's lighting regime. Seeds average as in the tables (mean ± std,
the tie rule). Unlike ``experiments/tables.py`` this imports torch and trav.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

GROUPS = (("trav_lit", "traversable, lit", True), ("trav_shadow", "traversable, in shadow", True),
          ("obst_lit", "obstacle, lit", False), ("obst_shadow", "obstacle, in shadow", False))


def _sun_maps(p, sequences, size: tuple[int, int]) -> dict[tuple[int, int], tuple[np.ndarray, str]]:
    """(sequence position, frame) -> ((H, W) sun map at ``size`` (W, H), lighting regime) for
    the ``sequences`` of the world of ``p`` (:class:`SynthParams`)."""
    import cv2

    from trav.datasets.synthetic.generate import sequence_world
    from trav.datasets.synthetic.shadows import sun_map

    out = {}
    for k, seq in enumerate(sequences):
        i = p.sequence_names.index(seq.name)
        world, _, poses, idx = sequence_world(p, i)
        for f in range(len(seq)):
            T = poses[idx[f]] @ p.calib.T_lidar_cam
            m = sun_map(world, T, p.calib.K, p.calib.image_size, sun_radius_deg=p.sun_radius_deg,
                        max_range=p.camera_max_range)
            out[k, f] = (cv2.resize(m, size, interpolation=cv2.INTER_NEAREST), world.light.get("regime", "default"))
    return out


def run_rates(run_dir: Path, cache: dict) -> dict[str, float]:
    """``{"<regime>/<group>": share predicted traversable}`` of one finished run."""
    import json

    import torch
    import yaml

    from trav.datasets.datamodule import TravDataModule
    from trav.models.image_encoder import image_normalization
    from trav.models.module import TravLightningModule
    from trav.stages.context import build_dataset

    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    thr = json.loads((run_dir / "metrics.json").read_text())["eval/threshold"]
    module = TravLightningModule.load_from_checkpoint(str(run_dir / "checkpoints" / "last.ckpt"), map_location="cpu")
    module.eval()
    mean, std = image_normalization(module.hparams.model_cfg["image_encoder"]["backbone"])
    ds_cfg = dict(cfg["dataset"], progress=False)
    dataset = build_dataset(ds_cfg)
    split = cfg.get("eval", {}).get("split", "test")
    size = list(cfg.get("eval", {}).get("image_size", [320, 192]))
    dm = TravDataModule([], dataset.sequences(split), None, batch_size=4,
                        frames_kwargs={"image_size": size, "mean": mean, "std": std})
    tds = dm.test_set
    key = repr(sorted(ds_cfg.items()))
    if key not in cache:
        cache[key] = _sun_maps(dataset.params, tds.sequences, tuple(size))
    maps = cache[key]
    hits: dict[str, list[int]] = {}
    j = 0
    with torch.inference_mode():
        for batch in dm.test_dataloader():
            prob = torch.sigmoid(module._logits(batch))[:, 0].numpy()
            for b in range(len(prob)):
                sun, regime = maps[tds.index[j]]
                gt = batch["gt"][b].numpy()
                pred = prob[b] >= thr
                for g, _, trav in GROUPS:
                    lit = sun >= 0.5 if g.endswith("lit") else sun < 0.5
                    m = (gt == (1 if trav else 0)) & lit & np.isfinite(sun)
                    acc = hits.setdefault(f"{regime}/{g}", [0, 0])
                    acc[0] += int(pred[m].sum())
                    acc[1] += int(m.sum())
                j += 1
    return {k: v[0] / v[1] for k, v in hits.items() if v[1] > 0}


def breakdown(sweep_dir: Path) -> str:
    from tqdm import tqdm

    from experiments.runs import ESTIMATION_ORDER, _order, collect
    from experiments.spread import cell, group_rows, mark_best, spread_note

    runs = [r for r in collect(sweep_dir) if "eval/threshold" in r["metrics"]
            and (Path(r["dir"]) / "checkpoints" / "last.ckpt").is_file()]
    if not runs:
        raise SystemExit(f"{sweep_dir}: no evaluated run with checkpoints/last.ckpt")
    cache: dict = {}
    for r in tqdm(runs, desc="shadow breakdown", unit="run"):
        r["metrics"] = run_rates(Path(r["dir"]), cache)
    keys = sorted({k for r in runs for k in r["metrics"]})
    groups: dict[str, list[dict]] = {}
    for r in runs:
        groups.setdefault(r["estimation_method"], []).append(r)
    rows = sorted((row for name, rs in groups.items() for row in group_rows(rs[0]["dataset"], name, rs, keys)),
                  key=lambda t: _order(t.name, ESTIMATION_ORDER))
    spread = max(t.n for t in rows) > 1
    regimes = list(dict.fromkeys(k.split("/")[0] for k in keys))
    lines = [f"**In and out of cast shadows** ({rows[0].dataset}, test split): % predicted traversable at "
             "each run's best-F1 threshold; lit: direct sun >= 0.5 of the disk. Higher is better for "
             "traversable ground, lower for obstacles.", "",
             "| Method | Light | " + " | ".join(h for _, h, _ in GROUPS) + " |", "|---|---|" + "---:|" * len(GROUPS)]
    for regime in regimes:
        cols = [f"{regime}/{g}" for g, _, _ in GROUPS]
        marks = {c: mark_best([None if t.mean.get(c) is None else 100 * t.mean[c] for t in rows],
                              [None if t.std.get(c) is None else 100 * t.std[c] for t in rows], trav, spread)
                 for c, (_, _, trav) in zip(cols, GROUPS, strict=True)}
        for j, t in enumerate(rows):
            cells = [cell(t.mean.get(c), t.std.get(c), marks[c][j], spread) for c in cols]
            lines.append(f"| {t.name} | {regime} | " + " | ".join(cells) + " |")
    note = spread_note(rows)
    return "\n".join(lines) + "\n" + (f"\n{note}\n" if note else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.shadow_breakdown", description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep_dir", type=Path)
    ap.add_argument("--out", type=Path, default=None, help="default: <sweep_dir>/table_shadows.md")
    args = ap.parse_args(argv)
    text = breakdown(args.sweep_dir)
    out = args.out or args.sweep_dir / "table_shadows.md"
    out.write_text(text)
    print(f"{text}\n({out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
