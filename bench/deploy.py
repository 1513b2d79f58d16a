"""Per-frame cost of the deployment path on the CPU (not a test: it prints a table).

Run from the repository root: ``python bench/deploy.py [--repeats 20] [--threads 1]``

Two cases, each a random-weight ``dual_stream`` of ``conf/model/dual_stream.yaml`` at the
training size ``train.image_size`` (320 x 192) and one synthetic 64 x 2048 scan (an
OS1-64-like ring: 131k rows, about a fifth of them NaN no-returns, the ground 1 m below):

* ``training size``: a camera at the training size itself (no resize);
* ``paper camera``: the paper's 1920 x 1200 camera (resized to 320 x 192 and back).

Rows (median and min ms per frame, interleaved so machine load hits them alike):
``image encoder`` (the bare timm backbone's forward), ``network only``
(``Predictor.forward`` on prepared inputs), ``predictor end to end`` (``Predictor.__call__``:
the LiDAR input built by the training's function, the resizes, the network, the per-point
lookup), then the ratios to the image encoder. The ``map update`` and ``predictor + map``
rows come from :func:`map_rows`: one map update of the case's scan (default 30 m grid at
0.1 m, ``bench/map_update.py``), and one predictor call plus one map update timed together.
Target (issue 10): the whole path under 100 ms per frame (10 Hz) with the map update under
10 ms on one CPU core.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

CASES = {"training size": (320, 192), "paper camera": (1920, 1200)}  # camera (W, H)
TRAIN_SIZE = (320, 192)  # conf/config.yaml train.image_size (W, H)


def scan_64x2048(seed: int = 0) -> np.ndarray:
    """(131072, 4) float32 x, y, z, intensity of a 64-beam, 2048-column spinning LiDAR 1 m above
    flat ground (vertical FOV +-22.5 deg as an Ouster OS1-64): beams below the horizon hit the
    ground (up to 80 m), those above hit walls 15-40 m away in half the columns and return
    nothing (NaN rows, as a driver writes no-returns) in the rest."""
    rng = np.random.default_rng(seed)
    elev = np.deg2rad(np.linspace(-22.5, 22.5, 64))[:, None]
    az = np.linspace(-np.pi, np.pi, 2048, endpoint=False)[None, :]
    with np.errstate(divide="ignore"):
        r_ground = np.where(elev < 0, 1.0 / np.sin(-elev), np.inf)
    r_wall = np.broadcast_to(rng.uniform(15, 40, (1, 2048)), (64, 2048))
    r = np.where(r_ground < 80, r_ground, r_wall)
    r = np.where((elev > 0) & (np.arange(2048)[None] % 2 == 0), np.nan, r)
    r = r + rng.normal(0, 0.01, r.shape)
    x, y, z = r * np.cos(elev) * np.cos(az), r * np.cos(elev) * np.sin(az), r * np.sin(elev)
    pts = np.stack([x, y, z, rng.uniform(0, 1, r.shape)], -1).reshape(-1, 4)
    pts[~np.isfinite(pts[:, 0])] = np.nan
    return pts.astype(np.float32)


def camera(W: int, H: int):
    """A forward camera 0.2 m below the LiDAR, horizontal FOV about 90 deg."""
    from trav.data import Calib

    R = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0]], np.float64)  # LiDAR -> OpenCV camera axes
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = R @ np.array([0.0, 0.0, 0.2])
    f = W / 2.0
    return Calib(np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]]), T, (W, H))


def default_model():
    """``conf/model/dual_stream.yaml`` with random image weights (timing does not depend on them)."""
    import yaml

    import trav.models  # noqa: F401
    from trav.registry import MODELS

    cfg = yaml.safe_load((REPO / "conf" / "model" / "dual_stream.yaml").read_text())
    cfg["image_encoder"]["weights"] = None
    return MODELS.build(cfg).eval()


def frame(W: int, H: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (H, W, 3), dtype=np.uint8), scan_64x2048(seed), camera(W, H)


def timed(fns: dict, repeats: int, sync=lambda: None) -> dict[str, tuple[float, float]]:
    """``{name: (median ms, min ms)}`` of each ``fn()``, interleaved, after 3 warm-up rounds."""
    times = {k: [] for k in fns}
    for i in range(repeats + 3):
        for k, f in fns.items():
            sync()
            t = time.perf_counter()
            f()
            sync()
            if i >= 3:
                times[k].append(1e3 * (time.perf_counter() - t))
    return {k: (float(np.median(v)), float(np.min(v))) for k, v in times.items()}


def predictor_calls(predictor, image, points, calib) -> dict:
    """The three timed calls of a case on a built predictor (the same for CPU and CUDA)."""
    import torch

    predictor(image, points, calib)  # fills the input buffers
    img, lid = predictor._buf["image"], predictor._buf["lidar"]
    encoder = predictor.model.image_encoder

    def enc():
        with torch.inference_mode(), torch.autocast(predictor.device.type,
                                                    dtype=_dtype(predictor.precision),
                                                    enabled=predictor.precision != "32"):
            encoder(img)

    def net():
        with torch.inference_mode():
            predictor.forward(img, lid)

    return {"image encoder": enc, "network only": net,
            "predictor end to end": lambda: predictor(image, points, calib)}


def _dtype(precision: str):
    from trav.deploy.predictor import PRECISIONS

    return PRECISIONS[precision]


def map_rows(predictor, image, points, calib, repeats: int,
             sync=lambda: None) -> list[tuple[str, tuple[float, float]]]:
    """``map update`` (one :class:`~trav.deploy.mapping.TraversabilityMap` update, default grid,
    of this case's scan with the predictor's per-point probabilities, the robot moving 0.15 m per
    scan: ``bench/map_update.py``'s :func:`moving_map`) and ``predictor + map`` (one predictor
    call and one map update of the same frame, timed together), on the predictor's device."""
    sys.path.insert(0, str(REPO / "bench"))
    from map_update import moving_map

    prob = predictor(image, points, calib).point_prob
    _, update = moving_map(str(predictor.device))
    t = timed({"map update": lambda: update(points, prob),
               "predictor + map": lambda: update(points, predictor(image, points, calib).point_prob)},
              repeats, sync)
    return list(t.items())


def table(results: dict[str, dict], title: str) -> str:
    lines = [title, "", "| case | row | median ms | min ms | x image encoder |", "|---|---|---:|---:|---:|"]
    for case, rows in results.items():
        enc = rows["image encoder"][0]
        for name, v in rows.items():
            lines.append(f"| {case} | {name} | {v[0]:.1f} | {v[1]:.1f} | {v[0] / enc:.2f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1: the issue's one core)")
    a = ap.parse_args()
    import torch

    from trav.deploy.predictor import Predictor

    torch.set_num_threads(a.threads)
    predictor = Predictor(default_model(), TRAIN_SIZE, device="cpu")
    results = {}
    for case, (W, H) in CASES.items():
        image, points, calib = frame(W, H)
        rows = timed(predictor_calls(predictor, image, points, calib), a.repeats)
        results[f"{case} {W}x{H}"] = {**rows, **dict(map_rows(predictor, image, points, calib, a.repeats))}
    print(table(results, f"CPU, {a.threads} torch thread(s), torch {torch.__version__}, dual_stream "
                         f"(effnet_lite0) at {TRAIN_SIZE[0]}x{TRAIN_SIZE[1]}, 64x2048 scan, "
                         f"median of {a.repeats}"))


if __name__ == "__main__":
    main()
