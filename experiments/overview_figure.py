"""The README's figure: a label of the run (its top row: footprint and prompts, sparse LiDAR
labels, the dense label, GT) over the run's traversability map.

``python -m experiments.overview_figure RUN_DIR [--out docs/img/overview.png] [--frame KEY]``

RUN_DIR is a run of ``stages=[label,train,eval,predict,map]`` (it needs ``figures/label_*.png``
and ``figures/map_*.png``); the default world's run made ``docs/img/overview.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np


def overview(run_dir: Path, out: Path, frame: str | None = None, width: int = 1600) -> Path:
    figs = run_dir / "figures"
    labels = sorted(figs.glob(f"label_{frame or '*'}.png"))
    maps = sorted(figs.glob("map_*.png"))
    if not labels or not maps:
        raise SystemExit(f"trav: error: {figs}: needs label_*.png and map_*.png (run stages=[label,train,eval,predict,map])")
    lab = cv2.imread(str(labels[len(labels) // 2]))
    # the label figure's top row of panels: cut where the panels end (the first row past a third
    # of the height that is mostly background), above the candidates' titles
    H = lab.shape[0]
    mostly_white = (lab > 240).all(axis=2).mean(axis=1) > 0.6
    below = np.flatnonzero(mostly_white[H // 3 :])
    top = lab[: H // 3 + (int(below[0]) if len(below) else H // 6) - H // 60]  # the titles overlap a few rows
    rows = [cv2.resize(im, (width, round(im.shape[0] * width / im.shape[1])), interpolation=cv2.INTER_AREA)
            for im in (top, cv2.imread(str(maps[0])))]
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), np.concatenate(rows, axis=0)):
        raise SystemExit(f"trav: error: {out}: cannot write the figure")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.overview_figure", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--out", type=Path, default=Path("docs/img/overview.png"))
    ap.add_argument("--frame", default=None, help="the label figure's frame key (default: the middle one)")
    a = ap.parse_args(argv)
    print(overview(a.run_dir, a.out, a.frame))
    return 0


if __name__ == "__main__":
    sys.exit(main())
