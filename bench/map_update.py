"""Benchmark of one traversability-map update (``trav.deploy.mapping``) per scan.

Run: ``python bench/map_update.py [--repeats 30] [--device cpu|cuda] [--baselines | --touched]``. Default grid
(``conf/config.yaml`` ``map.grid``: 30 m x 30 m at 0.1 m), an Ouster-like 64 x 2048 scan
(``bench/geometry.py``'s synthetic scene, 1 % NaN no-returns) with a per-point probability, the
robot driving 0.15 m per scan (1.5 m/s at 10 Hz, so the grid shifts most scans), one CPU
thread. Prints a markdown table of median / p90 times. Not a test: nothing is asserted.

:func:`bench_map_update` returns the rows; :func:`moving_map` is the per-scan update that
``bench/deploy.py`` times on its own frames (its "map update" and "predictor + map" rows).
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/geometry.py
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's trav, not an installed one
from geometry import ouster_scan  # noqa: E402

from trav.deploy.mapping import TraversabilityMap  # noqa: E402

# conf/config.yaml map.grid (the offroad dataset's labeling values)
DEFAULT_GRID = dict(size=30.0, resolution=0.1)


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def moving_map(device: str = "cpu", lidar_height: float = 1.0, step: float = 0.15):
    """A default-grid :class:`TraversabilityMap` and ``update(points, prob)``: one per-scan update
    with every layer read back (so the geometric layer, computed when read, is computed every
    scan: a map published after every scan, the most it can cost), the robot ``step`` m further
    along x each call (the grid shifts most scans, as at 1.5 m/s and 10 Hz). For
    ``bench/deploy.py``'s "map update" rows."""
    m = TraversabilityMap(**DEFAULT_GRID, device=device)
    T = np.eye(4)
    T[2, 3] = lidar_height

    def update(points, prob=None) -> None:
        T[0, 3] += step
        m.update_points(points, T, prob, lidar_height=lidar_height)
        m.tensors()

    return m, update


def bench_map_update(repeats: int = 30, device: str = "cpu", rows: int = 64, cols: int = 2048,
                     warmup: int = 3) -> list[dict]:
    """Time ``update_points`` (fusing one scan), the geometric layer (computed at the first read
    after an update), ``layers()`` and the sum of the three (a map read after every scan).
    Returns rows ``{"what", "median_ms", "p90_ms", "device", "points"}``."""
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    pts = ouster_scan(rows, cols)
    pts = np.concatenate([pts, rng.uniform(0, 1, (len(pts), 1))], 1).astype(np.float32)
    pts[rng.random(len(pts)) < 0.01] = np.nan
    prob = rng.uniform(0, 1, len(pts)).astype(np.float32)
    m = TraversabilityMap(**DEFAULT_GRID, device=device)
    T = np.eye(4)
    T[2, 3] = 1.0
    fuse, geo, layers, full = [], [], [], []
    for k in range(warmup + repeats):
        T[0, 3] += 0.15
        _sync(device)
        t0 = time.perf_counter()
        m.update_points(pts, T, prob, lidar_height=1.0)
        _sync(device)
        t1 = time.perf_counter()
        m.b_step  # noqa: B018 -- the first read computes the geometric layer
        _sync(device)
        t2 = time.perf_counter()
        m.layers()
        t3 = time.perf_counter()
        if k >= warmup:
            fuse.append(t1 - t0)
            geo.append(t2 - t1)
            layers.append(t3 - t2)
            full.append(t3 - t0)

    def row(what, ts):
        ts = 1e3 * np.asarray(ts)
        return {"what": what, "median_ms": float(np.median(ts)), "p90_ms": float(np.percentile(ts, 90)),
                "device": device, "points": len(pts)}

    return [row("fuse one scan (update_points: elevation, variance, semantic)", fuse),
            row("geometric layer (step, slope, baseline, T_geo; at the first read after an update)", geo),
            row("layers() to numpy (after the geometric layer)", layers),
            row("update + read every scan (a map published after every scan)", full)]


def bench_baselines(repeats: int = 25, device: str = "cpu", warmup: int = 3,
                    baselines: tuple[str, ...] = ("footprint", "driven", "zero")) -> list[dict]:
    """One map per ``map.grid.baseline`` rule, updated in turn on the same scan (interleaved,
    so a busy machine slows them alike: compare the rows, not their absolute times). Returns
    rows ``{"what", "median_ms", "p90_ms", "device", "points"}``."""
    torch.set_num_threads(1)
    pts = ouster_scan()
    maps = {b: TraversabilityMap(**DEFAULT_GRID, device=device, baseline=b) for b in baselines}
    poses = {b: np.eye(4) for b in baselines}
    times: dict[str, list[float]] = {b: [] for b in baselines}
    for k in range(warmup + repeats):
        for b, m in maps.items():
            poses[b][0, 3] += 0.15
            poses[b][2, 3] = 1.0
            _sync(device)
            t0 = time.perf_counter()
            m.update_points(pts, poses[b], lidar_height=1.0)
            m.b_step  # noqa: B018 -- the read computes the geometric layer, where the rules differ
            _sync(device)
            if k >= warmup:
                times[b].append(time.perf_counter() - t0)
    return [{"what": f"map update + geometric layer, baseline={b}", "median_ms": float(np.median(1e3 * np.asarray(t))),
             "p90_ms": float(np.percentile(1e3 * np.asarray(t), 90)), "device": device, "points": len(pts)}
            for b, t in times.items()]


def format_rows(rows: list[dict]) -> str:
    n = m = rows[0]["points"]
    head = f"Map update, {DEFAULT_GRID['size']:.0f} m x {DEFAULT_GRID['size']:.0f} m at {DEFAULT_GRID['resolution']} m, {n} points ({m // 2048}x2048), {rows[0]['device']}, 1 thread"
    lines = [head, "", "| step | median (ms) | p90 (ms) |", "|---|---:|---:|"]
    lines += [f"| {r['what']} | {r['median_ms']:.2f} | {r['p90_ms']:.2f} |" for r in rows]
    return "\n".join(lines)


def touched_cells(scans: int = 5, device: str = "cpu") -> str:
    """How much of the grid one scan can change: the share of cells it hits, of the bounding box
    of those cells, and of those cells grown by the step/slope window's half-width (the cells
    whose geometric value the scan can change). Whether "update the geometric layer only
    around the cells a scan touched" can pay off (issue 20)."""
    import torch.nn.functional as F

    m, update = moving_map(device)
    n, p = m.n, m.k // 2
    pts = ouster_scan()
    rows = []
    for _ in range(scans):
        update(pts)
        hit = (m._acc[0, : n * n] > 0).view(n, n)
        r, c = torch.nonzero(hit.any(1)).flatten(), torch.nonzero(hit.any(0)).flatten()
        box = (int(r.max() - r.min() + 1) * int(c.max() - c.min() + 1)) / (n * n)
        grown = F.max_pool2d(hit[None, None].float(), 2 * p + 1, stride=1, padding=p)[0, 0] > 0
        rows.append((float(hit.float().mean()), box, float(grown.float().mean())))
    a = np.mean(rows, axis=0)
    return (f"One scan ({len(pts)} points) on the {DEFAULT_GRID['size']:.0f} m grid, mean of {scans} scans: "
            f"hits {100 * a[0]:.1f}% of the cells; their bounding box covers {100 * a[1]:.0f}%, the cells "
            f"within the {m.k}x{m.k} window of a hit {100 * a[2]:.0f}%")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--baselines", action="store_true",
                    help="instead: the update per map.grid.baseline rule, interleaved (an A/B of their cost)")
    ap.add_argument("--touched", action="store_true",
                    help="instead: how much of the grid one scan hits and can change (no timing)")
    args = ap.parse_args()
    if args.touched:
        print(touched_cells(device=args.device))
        return
    if args.baselines:
        print(format_rows(bench_baselines(args.repeats, args.device)))
        return
    print(format_rows(bench_map_update(args.repeats, args.device)))


if __name__ == "__main__":
    main()
