"""The traversability map's geometric layer where the LiDAR cannot see the ground under the
robot (issue 25): on the real RELLIS-3D sample frame and on the synthetic world's drive.

``python -m experiments.map_blind_zone [--rellis DIR] [--frames N] [--no-drive] [--figure PNG] [OVERRIDE ...]``

OVERRIDEs are trav config overrides (``map.grid.baseline=zero``, ``dataset.seed=1``, ...);
they apply to the synthetic part, and ``map.grid.*`` ones to the RELLIS part too. Prints
markdown tables:

1. **RELLIS-3D frame** (``--rellis``, default ``../shared/data/rellis-3d-sample``; skipped
   when absent): one scan, no pose (the identity), the calibration's base frame
   (``base_height`` 1.2 m, as ``conf/dataset/rellis.yaml``), ``TraversabilityMap``'s defaults
   plus the ``map.grid.*`` overrides given. A point's score is the ``geo_trav`` of the cell it
   falls in (points in cells without a value are left out, and counted). Traversable points:
   the adapter's traversable classes (GT 1: dirt, grass, asphalt, concrete, mud, rubble);
   obstacle points: the GT-0 classes with a shape (tree, bush, pole, vehicle, object,
   building, log, person, fence, barrier; water and puddles are flat and left out). Printed:
   (``--figure PNG`` also draws its geometric layer with ``b = 0`` beside the settings given)
   the share of traversable points above 0.5, of obstacle points below 0.5, the ROC AUC of
   the score (traversable vs obstacle) and the baselines. **A measurement, never a tuning set.**
2. **The first frames of the synthetic drive** (the test split's first sequence of the
   configured world): per frame from the first scan on, the geometric layer's IoU (cells
   with a value, traversable at >= 0.5, against the BEV ground truth), the share of observed
   cells that have a value, the baselines and the share of the cells the robot drives over in
   the next 3 s (its footprint at the next 6 frames) that already have a value and are free.
3. **The whole drive**: ``stages=[map] map.semantic=false`` on the same world, its
   ``map/geo_iou`` (the map stage's own number, over the whole test drive's mosaic).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
OBSTACLE_CLASSES = ("tree", "bush", "pole", "vehicle", "object", "building", "log", "person", "fence", "barrier")


def compose(overrides: list[str]):
    from trav.run import compose_config

    return compose_config(overrides)


def grid_overrides(overrides: list[str]) -> dict:
    """``map.grid.KEY=VALUE`` overrides as TraversabilityMap keyword arguments."""
    import yaml

    out = {}
    for o in overrides:
        if o.startswith("map.grid."):
            k, v = o[len("map.grid."):].split("=", 1)
            out[k] = yaml.safe_load(v)
    return out


def auc(pos: np.ndarray, neg: np.ndarray) -> float:
    """ROC AUC of scores ``pos`` (should be high) vs ``neg`` (Mann-Whitney, ties count half)."""
    from scipy.stats import rankdata

    r = rankdata(np.concatenate([pos, neg]))
    n1, n0 = len(pos), len(neg)
    return float((r[:n1].sum() - n1 * (n1 + 1) / 2) / (n1 * n0)) if n1 and n0 else float("nan")


def point_cells(m, pts_world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(row i, column j, inside)`` (N,) of each world point's cell in map ``m``'s grid
    (``i``, ``j`` are 0 where ``inside`` is False)."""
    j = np.floor((pts_world[:, 0] - m.origin[0]) / m.resolution)
    i = np.floor((pts_world[:, 1] - m.origin[1]) / m.resolution)
    ok = np.isfinite(pts_world[:, :2]).all(1) & (i >= 0) & (i < m.n) & (j >= 0) & (j < m.n)
    return np.where(ok, i, 0).astype(int), np.where(ok, j, 0).astype(int), ok


def point_scores(m, layer: np.ndarray, pts_world: np.ndarray) -> np.ndarray:
    """(N,) value of ``layer`` in the cell of each world point (NaN outside the grid)."""
    i, j, ok = point_cells(m, pts_world)
    s = np.full(len(pts_world), np.nan)
    s[ok] = layer[i[ok], j[ok]]
    return s


def rellis_figure(root: Path, grids: dict[str, dict], path: Path) -> None:
    """Top-down geometric layer of the RELLIS-3D frame, one panel per named grid setting, the
    points of obstacle classes drawn over it (black) and the robot's footprint (blue)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trav.datasets.rellis import RELLIS_CLASSES, RellisDataset
    from trav.deploy.mapping import TraversabilityMap

    ds = RellisDataset(root=str(root), base_height=1.2)
    f = ds.sequences("all")[0][0]
    obst = np.isin(f.point_classes, [k for k, v in RELLIS_CLASSES.items() if v in OBSTACLE_CLASSES])
    fig, axes = plt.subplots(1, len(grids), figsize=(5.2 * len(grids), 4.6), squeeze=False, layout="constrained")
    for ax, (name, grid) in zip(axes[0], grids.items(), strict=True):
        m = TraversabilityMap(**grid)
        m.update_points(f.points, np.eye(4), T_base_lidar=f.calib.T_base_lidar)
        g = m.layers()["geo_trav"]
        ox, oy = m.origin
        ext = (ox, ox + m.n * m.resolution, oy, oy + m.n * m.resolution)
        im = ax.imshow(np.ma.masked_invalid(g), origin="lower", extent=ext, vmin=0, vmax=1,
                       cmap=plt.get_cmap("RdYlGn").with_extremes(bad="0.85"), interpolation="nearest")
        p = f.points[obst]
        ax.scatter(p[:, 0], p[:, 1], s=0.2, c="k", alpha=0.3, label="obstacle-class points")
        ax.add_patch(plt.Circle((0, 0), 0.5, fill=False, color="royalblue", lw=1.5))
        ax.set_xlim(-12, 15)
        ax.set_ylim(-12, 12)
        ax.set_title(f"{name}: b_step {m.b_step:.2f} m, b_slope {m.b_slope:.2f} rad ({m.baseline_source})", fontsize=9)
        ax.set_xlabel("x forward (m)")
        ax.set_aspect("equal")
    axes[0][0].set_ylabel("y left (m)")
    axes[0][0].legend(loc="lower left", fontsize=7, markerscale=20)
    fig.colorbar(im, ax=list(axes[0]), fraction=0.03, label="geometric traversability (grey: unknown)")
    fig.suptitle("RELLIS-3D frame 000104, one scan: the map's geometric layer (blue circle: the robot's footprint)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def rellis_row(root: Path, grid: dict) -> dict:
    from trav.datasets.rellis import RELLIS_CLASSES, RellisDataset
    from trav.deploy.mapping import TraversabilityMap

    ds = RellisDataset(root=str(root), base_height=1.2)
    f = ds.sequences("all")[0][0]
    m = TraversabilityMap(**grid)
    m.update_points(f.points, np.eye(4), T_base_lidar=f.calib.T_base_lidar)  # no pose: the identity
    s = point_scores(m, m.layers()["geo_trav"], f.points[:, :3].astype(np.float64))
    gt = ds.class_map(f.point_classes.astype(np.int64))
    obst = np.isin(f.point_classes, [k for k, v in RELLIS_CLASSES.items() if v in OBSTACLE_CLASSES])
    t, o = (gt == 1) & np.isfinite(s), obst & np.isfinite(s)
    return {"trav_above": float((s[t] > 0.5).mean()), "obst_below": float((s[o] < 0.5).mean()),
            "auc": auc(s[t], s[o]), "b_step": m.b_step, "b_slope": m.b_slope, "n_trav": int(t.sum()),
            "n_obst": int(o.sum()), "no_value": int(((gt == 1) | obst).sum() - t.sum() - o.sum())}


def first_frames(cfg, n_frames: int) -> list[dict]:
    from omegaconf import OmegaConf

    from trav.datasets.synthetic.bev_gt import synthetic_bev_gt
    from trav.deploy.mapping import TraversabilityMap
    from trav.metrics import LabelMetricsAccumulator
    from trav.stages.build_map import Mosaic, _base_xy
    from trav.stages.context import build_dataset

    ds = build_dataset(cfg.dataset)
    seq = ds.sequences(str(cfg.map.split))[0]
    grid = OmegaConf.to_container(cfg.map.grid, resolve=True)
    m = TraversabilityMap(**grid, device="cpu")
    xy = _base_xy(seq)
    mosaic = Mosaic(m, xy)
    gt_all = synthetic_bev_gt(ds, seq.name, mosaic.origin, mosaic.resolution, mosaic.layers["trav"].shape)
    cx, cy = mosaic.origin[0] + (np.arange(gt_all.shape[1]) + 0.5) * m.resolution, \
        mosaic.origin[1] + (np.arange(gt_all.shape[0]) + 0.5) * m.resolution
    X, Y = np.meshgrid(cx, cy)
    r = float(grid.get("footprint_radius", 0.5))
    rows = []
    for k in range(min(n_frames, len(seq))):
        m.update(seq[k])
        L = m.layers()
        i0, j0 = m._iy0 - mosaic.iy0, m._ix0 - mosaic.ix0
        gt = gt_all[i0:i0 + m.n, j0:j0 + m.n]
        geo = L["geo_trav"]
        ok = np.isfinite(geo)
        acc = LabelMetricsAccumulator()
        acc.update(np.where(ok, (geo >= 0.5).astype(np.uint8), 0), np.where(ok, gt, 255))
        seen = L["observed_count"] > 0
        path = np.zeros(gt_all.shape, bool)
        for q in xy[k + 1:k + 7]:
            path |= (X - q[0]) ** 2 + (Y - q[1]) ** 2 <= r * r
        path = path[i0:i0 + m.n, j0:j0 + m.n] & (gt == 1)
        rows.append({"frame": k, "iou": acc.compute()["iou"] if ok.any() else float("nan"),
                     "valued": float(ok[seen].mean()) if seen.any() else 0.0,
                     "b_step": m.b_step, "b_slope": m.b_slope, "rule": getattr(m, "baseline_source", "?"),
                     "path_valued": float(ok[path].mean()) if path.any() else float("nan"),
                     "path_free": float((geo[path & ok] >= 0.5).mean()) if (path & ok).any() else float("nan")})
    return rows


def whole_drive(overrides: list[str]) -> dict:
    from trav.run import run

    cfg = compose([*overrides, "stages=[map]", "map.semantic=false"])
    with tempfile.TemporaryDirectory() as d:
        return run(cfg, Path(d) / "run")


def fmt(v: float, pct: bool = True) -> str:
    return "n/a" if not np.isfinite(v) else f"{100 * v:.1f}" if pct else f"{v:.3f}"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rellis", type=Path, default=REPO.parent / "shared" / "data" / "rellis-3d-sample")
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--no-drive", action="store_true", help="skip the whole-drive map stage")
    ap.add_argument("--figure", type=Path, help="also write the RELLIS frame's geometric layer, b = 0 beside these settings, here")
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args(argv)
    print(f"overrides: {' '.join(a.overrides) or '(none)'}\n")
    if (a.rellis / "Rellis-3D").is_dir():
        r = rellis_row(a.rellis, grid_overrides(a.overrides))
        print("| RELLIS-3D frame 000104 | traversable points > 0.5 (%) | obstacle points < 0.5 (%) | AUC | b_step (m) | b_slope (rad) |")
        print("|---|---:|---:|---:|---:|---:|")
        print(f"| geo layer | {fmt(r['trav_above'])} | {fmt(r['obst_below'])} | {fmt(r['auc'], False)} | "
              f"{r['b_step']:.3f} | {r['b_slope']:.3f} |")
        print(f"\n({r['n_trav']} traversable and {r['n_obst']} obstacle points in cells with a value; "
              f"{r['no_value']} in cells without)\n")
        if a.figure:
            g = grid_overrides(a.overrides)
            rellis_figure(a.rellis, {"b = 0 (before)": {**g, "baseline": "zero"}, "these settings": g}, a.figure)
            print(f"wrote {a.figure}\n")
    else:
        print(f"(no RELLIS-3D sample at {a.rellis}: skipped)\n")
    cfg = compose(a.overrides)
    rows = first_frames(cfg, a.frames)
    print("| frame | geo IoU (%) | observed cells with a value (%) | baseline rule | b_step (m) | b_slope (rad) | next 3 s of path: with a value (%) | of those free (%) |")
    print("|---:|---:|---:|---|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['frame']} | {fmt(r['iou'])} | {fmt(r['valued'])} | {r['rule']} | {r['b_step']:.3f} | {r['b_slope']:.3f} | "
              f"{fmt(r['path_valued'])} | {fmt(r['path_free'])} |")
    if not a.no_drive:
        m = whole_drive(a.overrides)
        print(f"\nwhole test drive ({int(m['map/frames'])} frames), stages=[map] map.semantic=false: "
              f"map/geo_iou {fmt(m['map/geo_iou'])}, map/geo_fpr {fmt(m['map/geo_fpr'])}, "
              f"map/geo_fnr {fmt(m['map/geo_fnr'])}, map/ms_per_update {m['map/ms_per_update']:.1f}")


if __name__ == "__main__":
    sys.exit(main())
