"""Where do ``labeler=ours``' negative prompts (P-) land? An analysis of a labelled run.

``python -m experiments.negative_prompts RUN_DIR [--frames 6] [--split train]``

The run's labeler is rebuilt from its ``config.yaml`` and relabels ``--frames`` frames spread
over the split (in memory; no store is read or written). For the P- prompts that go to the
final SAM call (after farthest-point sampling, the label's debug ``neg_prompts``) it prints:
the class of the pixel under each (from the dataset's class images), the GT under each, and
for those on GT-traversable pixels the distance in pixels to the nearest GT-obstacle pixel
(``cv2.distanceTransform``): a few pixels means the foot of an obstacle seen at its border;
more means ground whose step window reaches an obstacle. Needs a dataset with class images
(the synthetic worlds).
"""

from __future__ import annotations

import argparse
import collections
import sys
from pathlib import Path

import numpy as np


def analyse(run_dir: Path, frames: int = 6, split: str = "train") -> dict:
    """``{"per_frame": [n P- per frame], "pixel_class": Counter, "gt": Counter, "dist_px": [...]}``."""
    import cv2
    from omegaconf import OmegaConf

    from experiments.label_attribution import relabel_spread
    from trav.geometry.projection import pixel_lookup

    cfg = OmegaConf.load(run_dir / "config.yaml")
    if str(cfg.labeler.name) != "ours":
        raise SystemExit(f"{run_dir}: labeler={cfg.labeler.name}: only ours has negative prompts")
    names, labelled = relabel_spread(cfg, run_dir / "negative_prompts", frames, split)
    out = {"per_frame": [], "pixel_class": collections.Counter(), "gt": collections.Counter(), "dist_px": []}
    for _, frame, res in labelled:
        if frame.pixel_classes is None:
            continue
        neg = np.asarray(res.debug["neg_prompts"], np.float32).reshape(-1, 2)
        out["per_frame"].append(len(neg))
        if not len(neg):
            continue
        out["pixel_class"].update(names.get(int(c), str(int(c))) for c in pixel_lookup(frame.pixel_classes, neg))
        gt = pixel_lookup(frame.gt, neg)
        out["gt"].update(int(g) for g in gt)
        free = (frame.gt != 0).astype(np.uint8)  # distance to the nearest GT-obstacle pixel
        dist = cv2.distanceTransform(free, cv2.DIST_L2, 3)
        out["dist_px"] += [round(float(d), 1) for d in pixel_lookup(dist, neg[gt == 1])]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.negative_prompts", description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a run dir of labeler=ours (config.yaml)")
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--split", default="train")
    a = ap.parse_args(argv)
    if not (a.run / "config.yaml").is_file():
        print(f"trav: error: {a.run}: no config.yaml (not a run dir)", file=sys.stderr)
        return 1
    r = analyse(a.run, a.frames, a.split)
    on_trav = r["gt"].get(1, 0)
    print(f"{a.run}: P- per frame (after FPS): {r['per_frame']}")
    print(f"pixel class under P-: {dict(r['pixel_class'].most_common())}")
    print(f"GT under P-: obstacle {r['gt'].get(0, 0)}, traversable {on_trav}, ignore {r['gt'].get(255, 0)}")
    print(f"P- on traversable pixels, px to the nearest obstacle pixel: {sorted(r['dist_px'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
