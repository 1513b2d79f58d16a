"""Why the RELLIS-3D frame's traversable points (grass) score low in the map's geometric layer
(issue 25): a diagnosis of the rule as it is, no rule chosen here.

``python -m experiments.map_blind_zone_grass [--rellis DIR] [OVERRIDE ...]``

The same frame, map and point scores as :func:`experiments.map_blind_zone.rellis_row`
(``map.grid.*`` overrides apply), then per traversable point: which term of ``T_geo`` is low
(the map rebuilt with ``w_slope = 0`` gives the step term alone, ``w_step = 0`` the slope
term; the baselines do not depend on the weights), its range from the sensor, the scan's
points in its cell, the observed cells in its ``geo_window``, and whether that window holds a
cell with a point of an obstacle class that the map keeps (below its height ramp, past
``min_range``): the window is robot-sized, so a cell within half a window of a bush scores the
bush's height, by design (a robot centred there touches it). Prints markdown tables. The
frame is a measurement, never a tuning set: nothing printed here picks a knob. Last, the
window's size on the synthetic box of ``tests/test_map_blind_zone.py`` (run from the
repository root: it imports that test's scene).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from experiments.map_blind_zone import (
    OBSTACLE_CLASSES,
    REPO,
    grid_overrides,
    point_cells,
    point_scores,
)

RANGES = ((0, 6), (6, 8), (8, 10), (10, 12), (12, 14), (14, 40))


def _detrended_step(E: np.ndarray, i: int, j: int, p: int) -> float:
    """max - min of the residuals of a least-squares plane over the observed cells of the
    window centred on (i, j) (the step with the window's slope taken out)."""
    n = E.shape[0]
    sl = (slice(max(0, i - p), min(n, i + p + 1)), slice(max(0, j - p), min(n, j + p + 1)))
    w = E[sl]
    yy, xx = np.mgrid[sl]
    ok = np.isfinite(w)
    if ok.sum() < 4:
        return float("nan")
    A = np.c_[xx[ok], yy[ok], np.ones(ok.sum())]
    c, *_ = np.linalg.lstsq(A, w[ok], rcond=None)
    r = w[ok] - A @ c
    return float(r.max() - r.min())


def diagnose(root: Path, grid: dict) -> dict:
    from scipy.ndimage import convolve, maximum_filter

    from trav.datasets.rellis import RELLIS_CLASSES, RellisDataset
    from trav.deploy.mapping import TraversabilityMap

    ds = RellisDataset(root=str(root), base_height=1.2)
    f = ds.sequences("all")[0][0]
    pts = f.points[:, :3].astype(np.float64)
    maps = {}
    for name, over in (("geo", {}), ("step", {"w_slope": 0.0}), ("slope", {"w_step": 0.0})):
        m = TraversabilityMap(**{**grid, **over})
        m.update_points(f.points, np.eye(4), T_base_lidar=f.calib.T_base_lidar)
        maps[name] = m
    m = maps["geo"]
    L = m.layers()
    s = point_scores(m, L["geo_trav"], pts)
    t_step = point_scores(m, maps["step"].layers()["geo_trav"], pts)
    t_slope = point_scores(m, maps["slope"].layers()["geo_trav"], pts)
    gt = ds.class_map(f.point_classes.astype(np.int64))
    cls = f.point_classes
    i, j, inb = point_cells(m, pts)
    n, k = m.n, m.k
    # the map's own point filter (mapping.update_points): past min_range, below the height ramp
    base = np.linalg.inv(np.asarray(f.calib.T_base_lidar, dtype=np.float64))[:3, 3]
    hd = np.hypot(pts[:, 0] - base[0], pts[:, 1] - base[1])
    zb = pts[:, 2] - m.base_z
    kept = ((pts ** 2).sum(1) >= m.min_range ** 2) & (zb <= m.max_height + m.ramp_slope * np.maximum(0.0, hd - m.ramp_start))
    obst = np.isin(cls, [c for c, v in RELLIS_CLASSES.items() if v in OBSTACLE_CLASSES])
    ob_cell = np.zeros((n, n), bool)
    sel = obst & kept & inb
    ob_cell[i[sel], j[sel]] = True
    ob_win = maximum_filter(ob_cell.astype(np.uint8), size=k, mode="constant").astype(bool)[i, j]
    ppc = np.bincount((i * n + j)[kept & inb], minlength=n * n).reshape(n, n)[i, j]
    win_cells = convolve((L["observed_count"] > 0).astype(np.int32), np.ones((k, k), np.int32), mode="constant")[i, j]
    rng = np.linalg.norm(pts, axis=1)
    T = (gt == 1) & np.isfinite(s)
    low = T & (s <= 0.5)
    E = np.where(L["observed_count"] > 0, L["elevation"] - m.base_z, np.nan)
    return dict(m=m, s=s, t_step=t_step, t_slope=t_slope, cls=cls, names=RELLIS_CLASSES, T=T, low=low,
                ob_win=ob_win, ppc=ppc, win_cells=win_cells, rng=rng, zb=zb, i=i, j=j, E=E)


def box_windows(windows=(1.0, 0.7, 0.5)) -> list[tuple[float, int, float, float]]:
    """The scene of ``tests/test_map_blind_zone.py`` (rough ground, a 0.5 m high 1 m x 1 m box
    4 m ahead, 1.5 m left, blind within 2.5 m) at each ``geo_window``: ``(window, cells, geo_trav
    at the box's centre, share of the rough ground's cells >= 0.5)``. A window smaller than an
    obstacle's top sees only the top's own roughness there."""
    from tests.test_map_blind_zone import blind_scan, box_beside, ground_cells
    from tests.test_mapping import at, pose
    from trav.deploy.mapping import TraversabilityMap

    out = []
    for w in windows:
        m = TraversabilityMap(size=20.0, resolution=0.1, geo_window=w)
        m.update_points(blind_scan(box_beside), pose(), lidar_height=1.0)
        L = m.layers()
        out.append((w, m.k, at(m, L, "geo_trav", 4.05, 1.55), float((ground_cells(m, L) >= 0.5).mean())))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rellis", type=Path, default=REPO.parent / "shared" / "data" / "rellis-3d-sample")
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args(argv)
    if not (a.rellis / "Rellis-3D").is_dir():
        print(f"(no RELLIS-3D sample at {a.rellis})")
        return 1
    d = diagnose(a.rellis, grid_overrides(a.overrides))
    m, s, T, low, cls, ob = d["m"], d["s"], d["T"], d["low"], d["cls"], d["ob_win"]
    print(f"overrides: {' '.join(a.overrides) or '(none)'}; b_step {m.b_step:.3f} m, b_slope {m.b_slope:.3f} rad "
          f"({m.baseline_source}); window {m.k} cells ({m.k * m.resolution:.1f} m)\n")
    print("| traversable class | points | > 0.5 (%) |\n|---|---:|---:|")
    for c in np.unique(cls[T]):
        sel = T & (cls == c)
        print(f"| {d['names'][int(c)]} | {sel.sum()} | {100 * (s[sel] > 0.5).mean():.1f} |")
    print(f"| all | {T.sum()} | {100 * (s[T] > 0.5).mean():.1f} |\n")
    print(f"traversable points at <= 0.5: {low.sum()}; their step term < 0.5: {100 * (d['t_step'][low] < 0.5).mean():.1f}%, "
          f"slope term < 0.5: {100 * (d['t_slope'][low] < 0.5).mean():.1f}%\n")
    print("| traversable points | points | share (%) | > 0.5 (%) |\n|---|---:|---:|---:|")
    for name, sel in (("an obstacle-class cell in the window", T & ob), ("none in the window", T & ~ob)):
        print(f"| {name} | {sel.sum()} | {100 * sel.sum() / T.sum():.1f} | {100 * (s[sel] > 0.5).mean():.1f} |")
    bound = ((T & ~ob).sum() + (T & ob & (s > 0.5)).sum()) / T.sum()
    print(f"\nupper bound, every point with no obstacle-class cell in its window above 0.5 and the others as now: "
          f"{100 * bound:.1f}%\n")
    print("| range (m) | traversable points | > 0.5 (%) | obstacle-class cell in window (%) | > 0.5 without one (%) "
          "| scan points per cell (median) | observed cells in window (median) |\n|---|---:|---:|---:|---:|---:|---:|")
    for lo, hi in RANGES:
        sel = T & (d["rng"] >= lo) & (d["rng"] < hi)
        if not sel.any():
            continue
        w = sel & ~ob
        print(f"| {lo}-{hi} | {sel.sum()} | {100 * (s[sel] > 0.5).mean():.1f} | {100 * ob[sel].mean():.1f} | "
              f"{100 * (s[w] > 0.5).mean():.1f} | {np.median(d['ppc'][sel]):.0f} | {np.median(d['win_cells'][sel]):.0f} |")
    rest, free = low & ~ob, T & ~ob & (s > 0.5)
    p = m.k // 2
    print("\n| no obstacle-class cell in the window | points | range (m, median) | scan points per cell (median) "
          "| height above the base's ground (m, median) | step (m, median) | step with the window's plane taken out (m, median) |"
          "\n|---|---:|---:|---:|---:|---:|---:|")
    for name, sel in (("scoring <= 0.5", rest), ("scoring > 0.5", free)):
        cells = np.unique(np.stack([d["i"][sel], d["j"][sel]], 1), axis=0)
        det = np.array([_detrended_step(d["E"], a, b, p) for a, b in cells])
        win = d["E"]
        steps = []
        for a, b in cells:
            w = win[max(0, a - p):a + p + 1, max(0, b - p):b + p + 1]
            steps.append(np.nanmax(w) - np.nanmin(w))
        print(f"| {name} | {sel.sum()} | {np.median(d['rng'][sel]):.1f} | {np.median(d['ppc'][sel]):.0f} | "
              f"{np.median(d['zb'][sel]):.2f} | {np.median(steps):.3f} | {np.nanmedian(det):.3f} |")
    classes = {d["names"][int(c)]: int((rest & (cls == c)).sum()) for c in np.unique(cls[rest])}
    print(f"\n(of those scoring <= 0.5: {classes})\n")
    print("| tests/test_map_blind_zone.py's box, geo_window (m) | cells | geo_trav at the box's centre | rough ground >= 0.5 (%) |"
          "\n|---:|---:|---:|---:|")
    for w, k, c, g in box_windows():
        print(f"| {w} | {k} | {c:.2f} | {100 * g:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
