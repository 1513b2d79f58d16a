"""Pictures of the appearance traps (``docs/synthetic-world.md``, ``docs/img/trap_*.png``).

``python -m trav.datasets.synthetic.trap_figures [OUT_DIR]`` renders, from the preset's world
(``dataset=synthetic_hard``, off-road, seed 0; only the sequences shown are built):

- ``trap_shadows.png``: a midday and an evening frame, each without and with cast shadows;
- ``trap_lighting.png``: a train frame (midday) beside the two test regimes (evening, overcast);
- ``trap_camouflage.png``: camouflaged blocks (outlined) in sun and under overcast light;
- ``trap_tall_grass.png``: tall grass (outlined) in the image, and its LiDAR returns coloured
  by height above the ground.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from trav.datasets.synthetic.generate import SynthParams, render_frame, sequence_world
from trav.datasets.synthetic.textures import CLS
from trav.io import write_png

#: the preset's traps (conf/dataset/synthetic_hard.yaml), off-road, seed 0
HARD = SynthParams(kind="offroad", num_sequences=5, test_sequences=2, shadows=True, lighting="shift",
                   camouflage=50.0, tall_grass=12.0)


def _label(img: np.ndarray, text: str) -> np.ndarray:
    out = img.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 18), (0, 0, 0), -1)
    cv2.putText(out, text, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def _outline(img: np.ndarray, mask: np.ndarray, colour=(255, 0, 255)) -> np.ndarray:
    out = img.copy()
    m = mask.astype(np.uint8)
    edge = cv2.dilate(m, np.ones((3, 3), np.uint8)) & ~m.astype(bool)
    out[edge.astype(bool)] = colour
    return out


def _row(tiles: list[np.ndarray]) -> np.ndarray:
    gap = np.full((tiles[0].shape[0], 4, 3), 255, np.uint8)
    parts = []
    for t in tiles:
        parts += [t, gap]
    return np.concatenate(parts[:-1], 1)


def _frame(p: SynthParams, world, poses, idx, i: int, k: int):
    return render_frame(p, world, poses[idx[k]], i, k)


def _best_frame(p: SynthParams, world, poses, idx, i: int, cls_id: int):
    """The frame (of a few spread over the sequence) where class ``cls_id`` fills most pixels."""
    best = None
    for k in np.linspace(0, len(idx) - 1, 6).round().astype(int):
        f = _frame(p, world, poses, idx, i, int(k))
        share = (f[1] == cls_id).mean()
        if best is None or share > best[0]:
            best = (share, int(k), f)
    return best[1], best[2]


def shadows_figure(out: Path) -> Path:
    """A midday (train) and an evening (test) frame, each without and with cast shadows."""
    p = HARD
    tiles = []
    for i, when in ((0, "midday"), (3, "evening")):
        world, _, poses, idx = sequence_world(p, i)
        k = len(idx) // 2
        tiles += [_label(_frame(replace(p, shadows=False), world, poses, idx, i, k)[0], f"{when}: shadows off"),
                  _label(_frame(p, world, poses, idx, i, k)[0], f"{when}: shadows on")]
    write_png(out / "trap_shadows.png", np.concatenate([_row(tiles[:2]), np.full((4, 2 * tiles[0].shape[1] + 4, 3), 255, np.uint8),
                                                        _row(tiles[2:])], 0), rgb=True)
    return out / "trap_shadows.png"


def lighting_figure(out: Path) -> Path:
    p = HARD
    tiles = []
    for i, name in ((0, "train: midday"), (3, "test: evening"), (4, "test: overcast")):
        world, _, poses, idx = sequence_world(p, i)
        tiles.append(_label(_frame(p, world, poses, idx, i, len(idx) // 2)[0], name))
    write_png(out / "trap_lighting.png", _row(tiles), rgb=True)
    return out / "trap_lighting.png"


def camouflage_figure(out: Path) -> Path:
    """The overcast test sequence's frame with the most camouflage, in its own light and re-lit
    by the first train sequence's midday sun (the same world otherwise)."""
    p = HARD
    world, _, poses, idx = sequence_world(p, 4)
    k, (img_flat, pcls, _, _) = _best_frame(p, world, poses, idx, 4, CLS["camo_rock"])
    overcast = world.light
    world.light = sequence_world(p, 0)[0].light
    img_sun = _frame(p, world, poses, idx, 4, k)[0]
    world.light = overcast
    m = pcls == CLS["camo_rock"]
    tiles = [_label(img_sun, "camo blocks, midday sun"), _label(img_flat, "same, overcast (test)"),
             _label(_outline(img_flat, m), "camo_rock outlined")]
    write_png(out / "trap_camouflage.png", _row(tiles), rgb=True)
    return out / "trap_camouflage.png"


def tall_grass_figure(out: Path) -> Path:
    from trav.geometry.projection import project_points
    from trav.viz import colorize, draw_points

    p = HARD
    world, _, poses, idx = sequence_world(p, 3)
    k, (img, pcls, pts, ptc) = _best_frame(p, world, poses, idx, 3, CLS["tall_grass"])
    T = poses[idx[k]]
    pw = pts[:, :3].astype(np.float64) @ T[:3, :3].T + T[:3, 3]
    hag = pw[:, 2] - world.height_at(pw[:, 0], pw[:, 1])
    proj = project_points(pts, p.calib, occlusion=True)
    v = proj.valid & (hag < 1.0)
    lidar = draw_points((img * 0.4).astype(np.uint8), proj.uv[v], colorize(hag[v], 0.0, 0.5), radius=2)
    tiles = [_label(_outline(img, pcls == CLS["tall_grass"], (255, 255, 0)), "tall_grass outlined (GT: traversable)"),
             _label(lidar, "LiDAR height above ground 0-0.5 m")]
    write_png(out / "trap_tall_grass.png", _row(tiles), rgb=True)
    return out / "trap_tall_grass.png"


def main(argv: list[str] | None = None) -> int:
    from tqdm import tqdm

    out = Path((argv if argv is not None else sys.argv[1:] or ["docs/img"])[0])
    out.mkdir(parents=True, exist_ok=True)
    for make in tqdm((shadows_figure, lighting_figure, camouflage_figure, tall_grass_figure), desc="trap figures"):
        print(make(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
