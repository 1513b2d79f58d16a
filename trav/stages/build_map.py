"""``stages=[map]``: the traversability elevation map along each drive (paper Sec. IV-E).

Per sequence of ``map.split`` (or ``dataset.sequences``), frame by frame: the network's
per-pixel probability (``predictions/<seq>/<frame_id>.png`` of the ``predict`` stage, from
this run or ``map.predictions=DIR``; where there is none, the predictor runs on the frame
itself) is sampled at each scan point's pixel and fused, with the scan, into a
:class:`~trav.deploy.mapping.TraversabilityMap` that moves with the pose. Frames without a
pose are skipped and counted. What the robot-centric grid holds is pasted into a
world-fixed mosaic of the whole drive, which is written as

* ``map/<seq>/layers.npz``: every layer, ``origin`` (lower-left corner, world x, y),
  ``resolution`` and the driven ``trajectory`` (F, 2);
* ``map/<seq>/costmap.pgm`` + ``costmap.yaml`` (ROS map_server format, :mod:`trav.deploy.costmap`);
* ``figures/map_<seq>.png``: top-down layers with the trajectory (the paper's Fig. 7 bottom row).

A move of the base larger than ``map.max_pose_jump`` between two posed frames (a pose glitch,
a gap in the trajectory) ends the map there and starts a new segment, ``map/<seq>.1/``,
``map/<seq>.2/``... (a warning names the frames; ``map/pose_jumps`` counts them), so a mosaic
never spans the jump. A grid or mosaic larger than half the free memory is a
:class:`~trav.errors.ConfigError` that says its size.

On the synthetic world (whose scenes know the truth everywhere) the observed cells are scored
against a BEV ground truth (:mod:`trav.datasets.synthetic.bev_gt`): ``map/iou``, ``map/fpr``,
``map/fnr`` of the fused layer, ``map/geo_{iou,fpr,fnr}`` / ``map/sem_*`` of each layer alone,
each on the cells where it has a value, and ``map/common_*`` (``common_iou``,
``common_geo_iou``, ``common_sem_fpr``, ...) on the cells where both layers have one (the
like-for-like comparison).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf
from tqdm import tqdm

from trav.deploy.mapping import LAYERS, TraversabilityMap
from trav.deploy.prediction import Prediction
from trav.errors import ConfigError, DataError, DataNotFoundError
from trav.metrics import LabelMetricsAccumulator
from trav.stages.context import RunContext

log = logging.getLogger("trav.map")


def prediction_from_png(path: Path, frame, threshold: float = 0.5, occlusion: bool = True) -> Prediction:
    """A :class:`Prediction` from a ``predict``-stage PNG (uint8 = round(probability x 255) at the
    camera's resolution): per point, the probability at its projected pixel (NaN where the
    point does not project into the image or is hidden, :func:`trav.geometry.project_points`)."""
    from trav.geometry import pixel_lookup, project_points
    from trav.io import read_probability_png

    prob = read_probability_png(path)
    W, H = frame.calib.image_size
    if prob.shape != (H, W):
        raise DataError(f"{path}: prediction is {prob.shape[1]}x{prob.shape[0]} but the camera is {W}x{H}; "
                        "rerun stages=[predict] for this dataset or point map.predictions= at its own predictions")
    proj = project_points(frame.points, frame.calib, occlusion=occlusion)
    point_prob = np.full(len(frame.points), np.nan, np.float32)
    point_prob[proj.valid] = pixel_lookup(prob, proj.uv[proj.valid])
    return Prediction(prob, point_prob, threshold, int(proj.valid.sum()))


class _Predictions:
    """PNG predictions where they exist, else the predictor (the ``predict`` stage's of this run,
    else loaded from the checkpoint on first need).

    ``threshold`` (fused value >= it is traversable: costmap, ``map/iou``): ``map.threshold``
    where set, else the network's own threshold, i.e. the best-F1 threshold the eval stage
    stored in the checkpoint (the predict stage's predictor, or the checkpoint the map would
    load), else 0.5 (no network, or one never evaluated)."""

    def __init__(self, ctx: RunContext):
        mcfg = ctx.cfg.map
        self.ctx = ctx
        self.dir = Path(mcfg.predictions) if mcfg.get("predictions") else ctx.out_dir / "predictions"
        self.occlusion = bool(mcfg.occlusion)
        self.semantic = bool(mcfg.semantic)
        self.predictor = ctx.state.get("predictor") if self.semantic else None
        self.from_png = self.from_network = 0
        self.threshold = float(mcfg.threshold) if mcfg.get("threshold") is not None else self._network_threshold()

    def _checkpoint(self) -> Path:
        ctx = self.ctx
        ckpt = ctx.cfg.map.get("checkpoint") or OmegaConf.select(ctx.cfg, "predict.checkpoint")
        return Path(ckpt) if ckpt else Path(ctx.state.get("checkpoint") or ctx.out_dir / "checkpoints" / "last.ckpt")

    def _network_threshold(self) -> float:
        if not self.semantic:
            return 0.5
        if self.predictor is not None:
            return float(self.predictor.threshold)
        path = self._checkpoint()
        if path.is_file():
            from trav.deploy.checkpoint import checkpoint_threshold

            thr = checkpoint_threshold(path, source="map.checkpoint=PATH")
            if thr is not None:
                return thr
        return 0.5

    def _load_predictor(self, why: Path):
        path = self._checkpoint()
        if not path.is_file():
            raise DataNotFoundError(
                f"{why}: no prediction there and no checkpoint at {path} to make one; run stages=[predict,map], "
                "set map.predictions=DIR or map.checkpoint=PATH, or map.semantic=false for a geometric map only")
        from trav.deploy.predictor import Predictor

        return Predictor.from_checkpoint(path, device=_device(self.ctx.cfg.map.device),
                                         source="map.checkpoint=PATH")

    def __call__(self, frame) -> Prediction | None:
        if not self.semantic:
            return None
        png = self.dir / frame.sequence / f"{frame.frame_id}.png"
        if png.is_file():
            self.from_png += 1
            return prediction_from_png(png, frame, self.threshold, self.occlusion)
        if self.predictor is None:
            self.predictor = self._load_predictor(png)
        self.from_network += 1
        pred = self.predictor(frame.image, frame.points, frame.calib)
        pred.threshold = self.threshold
        return pred


def _device(name: str) -> str:
    if name == "auto":
        import torch

        return "cuda" if torch.cuda.is_available() else "cpu"
    return str(name)


class Mosaic:
    """A world-fixed canvas of the whole drive at the map's resolution, aligned on the same
    global cells; :meth:`paste` copies the robot-centric grid's observed cells into it."""

    def __init__(self, tmap: TraversabilityMap, xy: np.ndarray):
        r, half = tmap.resolution, tmap.n // 2 + 1
        lo = np.floor(xy.min(0) / r).astype(np.int64) - half
        hi = np.floor(xy.max(0) / r).astype(np.int64) + half + 1
        self.ix0, self.iy0 = int(lo[0]), int(lo[1])
        shape = (int(hi[1] - lo[1]), int(hi[0] - lo[0]))
        need = len(LAYERS) * 4 * shape[0] * shape[1]
        avail = _too_large(need)
        if avail is not None:
            raise ConfigError(f"map: the drive's mosaic is {shape[1]}x{shape[0]} cells "
                              f"({shape[1] * r:.0f} x {shape[0] * r:.0f} m) and would take {need / 2**30:.1f} GiB "
                              f"({avail / 2**30:.1f} GiB free); raise map.grid.resolution, or map fewer "
                              "frames (dataset.sequences=...)")
        self.resolution = r
        self.layers = {k: np.zeros(shape, np.float32) if k == "observed_count" else np.full(shape, np.nan, np.float32)
                       for k in LAYERS}

    def paste(self, tmap: TraversabilityMap) -> None:
        L = tmap.layers()
        j0 = round(float(L["origin"][0]) / self.resolution) - self.ix0
        i0 = round(float(L["origin"][1]) / self.resolution) - self.iy0
        n = tmap.n
        H, W = self.layers["trav"].shape
        a0, a1, b0, b1 = max(i0, 0), min(i0 + n, H), max(j0, 0), min(j0 + n, W)
        if a0 >= a1 or b0 >= b1:
            return
        src = (slice(a0 - i0, a1 - i0), slice(b0 - j0, b1 - j0))
        seen = L["observed_count"][src] > 0
        for k in LAYERS:
            self.layers[k][a0:a1, b0:b1][seen] = L[k][src][seen]

    @property
    def origin(self) -> tuple[float, float]:
        return (self.ix0 * self.resolution, self.iy0 * self.resolution)


def _base_xy(seq) -> np.ndarray:
    """(F, 2) world x, y of the robot's base (grid centre) at each frame with a valid pose."""
    T = seq.poses[seq.pose_valid]
    if seq.calib.T_base_lidar is not None:
        T = T @ np.linalg.inv(seq.calib.T_base_lidar)
    return T[:, :2, 3]


def map_kwargs(ctx: RunContext) -> dict:
    grid = OmegaConf.to_container(ctx.cfg.map.grid, resolve=True)
    return {**grid, "device": _device(ctx.cfg.map.device)}


#: float32 (n, n) planes a TraversabilityMap holds (state 6, scratch 6, bins 4, geometric 1;
#: its three boolean masks are a float plane's worth together): what :func:`new_map` counts
_GRID_PLANES = 18


def new_map(ctx: RunContext) -> TraversabilityMap:
    """A :class:`TraversabilityMap` from ``map.grid``; a bad or too large grid is a
    :class:`ConfigError` naming the key (and the memory it would take), not a traceback or an
    allocation the machine cannot make."""
    kw = map_kwargs(ctx)
    res, size = float(kw["resolution"]), float(kw["size"])
    if not res > 0:
        raise ConfigError(f"map.grid.resolution: must be > 0 m per cell, got {res}; e.g. map.grid.resolution=0.1")
    n = int(round(size / res))
    need = _GRID_PLANES * 4 * n * n
    avail = _too_large(need)
    if avail is not None:
        raise ConfigError(f"map.grid: a {size:g} m grid at {res:g} m is {n}x{n} cells and would take "
                          f"{need / 2**30:.1f} GiB (this machine has {avail / 2**30:.1f} GiB free); "
                          "raise map.grid.resolution or lower map.grid.size")
    try:
        return TraversabilityMap(**kw)
    except (ValueError, TypeError) as e:
        raise ConfigError(f"map.grid: {e}") from None


def _too_large(need: int) -> int | None:
    """The bytes of memory available when ``need`` bytes exceed half of them, else None (also
    where the available memory is unknown)."""
    avail = _available_memory()
    return avail if avail is not None and need > avail // 2 else None


def _available_memory() -> int | None:
    """Bytes of memory available now (Linux ``MemAvailable``), None where unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def segments(seq, xy: np.ndarray, max_jump: float) -> list[np.ndarray]:
    """The frame indices with a valid pose, cut where the base moves more than ``max_jump``
    metres (x, y) between two consecutive posed frames: a pose glitch or a gap in the
    trajectory starts a new map segment instead of a mosaic the size of the jump. Each jump is
    a warning naming the sequence, the two frames and the distance. ``xy``: :func:`_base_xy`."""
    idx = np.flatnonzero(seq.pose_valid)
    if len(idx) == 0:
        return []
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    cut = np.flatnonzero(~(step <= max_jump)) + 1  # NaN steps cut too
    for c in cut:
        log.warning("map: sequence %s: the pose jumps %.4g m from frame %s to frame %s (more than "
                    "map.max_pose_jump=%g m): a new map segment starts at %s", seq.name, step[c - 1],
                    seq.frame_ids[idx[c - 1]], seq.frame_ids[idx[c]], max_jump, seq.frame_ids[idx[c]])
    return np.split(idx, cut)


def score(layers: dict[str, np.ndarray], gt: np.ndarray, threshold: float, accs: dict) -> None:
    """Add a sequence's observed cells to the per-layer confusion accumulators."""
    seen = layers["observed_count"] > 0
    geo, sem = np.isfinite(layers["geo_trav"]), np.isfinite(layers["sem_trav"])
    for name, key, where in (("iou", "trav", seen), ("geo_iou", "geo_trav", seen), ("sem_iou", "sem_trav", seen),
                             ("common_iou", "trav", geo & sem), ("common_geo_iou", "geo_trav", geo & sem),
                             ("common_sem_iou", "sem_trav", geo & sem)):
        v = layers[key]
        ok = where & np.isfinite(v)
        accs[name].update(np.where(ok, (v >= threshold).astype(np.uint8), 0), np.where(ok, gt, 255))


def semantic_source(from_png: int, from_network: int) -> str:
    """Where a sequence's semantic layer came from, for the figure: the predictor run by the
    map (``network``), ``predict``-stage PNGs (``prediction PNGs``: any source, e.g.
    ``map.predictions=DIR``), both, or nothing (``none``)."""
    if from_png and from_network:
        return "PNGs + network"
    return "prediction PNGs" if from_png else "network" if from_network else "none"


def map_figure(layers: dict, origin, resolution: float, traj: np.ndarray, path: Path, title: str,
               gt: np.ndarray | None = None, source: str = "network") -> None:
    """Top-down panels (elevation, geometric, semantic, fused, BEV GT where given), north up,
    world metres, the driven trajectory in blue (a dot at its end); ``source`` names where the
    semantic layer came from (:func:`semantic_source`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trav.viz import save_figure

    H, W = layers["trav"].shape
    ext = (origin[0], origin[0] + W * resolution, origin[1], origin[1] + H * resolution)
    panels = [("elevation (m)", layers["elevation"], "terrain", None), ("geometric traversability", layers["geo_trav"], "RdYlGn", (0, 1)),
              (f"semantic traversability ({source})", layers["sem_trav"], "RdYlGn", (0, 1)),
              ("fused traversability", layers["trav"], "RdYlGn", (0, 1))]
    if gt is not None:
        panels.append(("BEV ground truth", np.where(gt == 255, np.nan, gt.astype(np.float32)), "RdYlGn", (0, 1)))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.9 * len(panels) + 1.0, 3.6), squeeze=False,
                             sharex=True, sharey=True, layout="constrained")
    ims = []
    for ax, (name, img, cmap, lim) in zip(axes[0], panels, strict=True):
        cm = plt.get_cmap(cmap).with_extremes(bad="0.85")  # unknown: light grey
        kw = {"vmin": lim[0], "vmax": lim[1]} if lim else {}
        ims.append(ax.imshow(np.ma.masked_invalid(img), origin="lower", extent=ext, cmap=cm,
                             interpolation="nearest", **kw))
        if len(traj):
            ax.plot(traj[:, 0], traj[:, 1], "-", color="royalblue", lw=1.6, label="driven trajectory")
            ax.plot(traj[-1, 0], traj[-1, 1], "o", color="royalblue", ms=4)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("world x (m)")
        ax.set_aspect("equal")
    axes[0][0].set_ylabel("world y (m)")
    fig.colorbar(ims[0], ax=axes[0][0], fraction=0.046, label="elevation (m)")
    # one scale for every traversability panel: 1 traversable (green), 0 not (red)
    fig.colorbar(ims[1], ax=list(axes[0][1:]), fraction=0.046 / (len(panels) - 1), pad=0.01,
                 label="traversability (1: traversable)")
    if len(traj):
        axes[0][0].legend(loc="lower left", fontsize=7, framealpha=0.8)
    fig.suptitle(f"{title}; grey: not observed")
    save_figure(fig, path)


def _write_segment(ctx: RunContext, ds, seq_name: str, name: str, mosaic: Mosaic, traj: np.ndarray,
                   preds: _Predictions, synthetic: bool) -> np.ndarray | None:
    """Write ``map/<name>/`` (layers.npz, costmap); return the BEV ground truth on the
    synthetic world (else None). An unwritable output folder is a :class:`DataError`."""
    from trav.deploy.costmap import write_costmap

    out = ctx.out_dir / "map" / name
    try:
        out.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out / "layers.npz", **mosaic.layers, origin=np.asarray(mosaic.origin),
                            resolution=np.float64(mosaic.resolution), trajectory=traj)
        write_costmap(out, mosaic.layers["trav"], mosaic.origin, mosaic.resolution, preds.threshold)
    except OSError as e:
        raise DataError(f"{out}: cannot write the map ({e.strerror or e}); free space, or run with "
                        "hydra.run.dir=<a writable folder>") from None
    if not synthetic:
        return None
    from trav.datasets.synthetic.bev_gt import synthetic_bev_gt

    return synthetic_bev_gt(ds, seq_name, mosaic.origin, mosaic.resolution, mosaic.layers["trav"].shape)


def run_map(ctx: RunContext) -> dict[str, float]:
    mcfg = ctx.cfg.map
    ds = ctx.dataset
    preds = _Predictions(ctx)
    synthetic = hasattr(ds, "params") and mcfg.get("score", True)
    accs = {k: LabelMetricsAccumulator() for k in ("iou", "geo_iou", "sem_iou", "common_iou", "common_geo_iou", "common_sem_iou")}
    frames = skipped = recentres = n_seq = 0
    sources: dict[str, int] = {}  # the geometric baseline's rule per frame (TraversabilityMap.baseline_source)
    t_update = 0.0
    split = str(mcfg.split)
    if split != "all" and getattr(ds, "sequences_override", None) is None and not getattr(ds, "split", True):
        log.info("map: dataset %s defines no splits: mapping all its sequences", getattr(ds, "root", ""))
        split = "all"  # a folder drive without splits.yaml (as stages=[predict] does)
    max_jump = float(mcfg.get("max_pose_jump", 10.0))
    jumps = 0
    for seq in ds.sequences(split):
        valid = seq.pose_valid
        if not valid.any():
            log.warning("map: sequence %s has no poses; skipped (%d frames)", seq.name, len(seq))
            skipped += len(seq)
            continue
        skipped += int((~valid).sum())
        xy = _base_xy(seq)
        parts = segments(seq, xy, max_jump)
        jumps += len(parts) - 1
        for k, idx in enumerate(parts):
            name = seq.name if k == 0 else f"{seq.name}.{k}"  # map/<seq>/, map/<seq>.1/, ...
            tmap = new_map(ctx)
            traj = xy[np.searchsorted(np.flatnonzero(valid), idx)]
            mosaic = Mosaic(tmap, traj)
            png0, net0 = preds.from_png, preds.from_network
            for i in tqdm(idx, desc=f"map {name}", unit="frame"):
                frame = seq[int(i)]
                pred = preds(frame)
                t0 = time.perf_counter()
                tmap.update(frame, pred)
                t_update += time.perf_counter() - t0
                sources[tmap.baseline_source] = sources.get(tmap.baseline_source, 0) + 1
                mosaic.paste(tmap)
            frames += len(idx)
            recentres += tmap.recentres
            n_seq += k == 0
            gt = _write_segment(ctx, ds, seq.name, name, mosaic, traj, preds, synthetic)
            if gt is not None:
                score(mosaic.layers, gt, preds.threshold, accs)
            map_figure(mosaic.layers, mosaic.origin, mosaic.resolution, traj, ctx.figures_dir / f"map_{name}.png",
                       f"traversability map: {name} ({len(idx)} frames)", gt,
                       semantic_source(preds.from_png - png0, preds.from_network - net0))
    m = {"map/sequences": float(n_seq), "map/frames": float(frames), "map/skipped_no_pose": float(skipped),
         "map/recentres": float(recentres), "map/pose_jumps": float(jumps), "map/frames_from_png": float(preds.from_png),
         "map/frames_from_network": float(preds.from_network), "map/threshold": preds.threshold}
    m.update({f"map/baseline_{k}_frames": float(v) for k, v in sorted(sources.items())})
    if frames:
        m["map/ms_per_update"] = 1e3 * t_update / frames
    if synthetic and accs["iou"].counts.sum():
        fused = accs["iou"].compute()
        m.update({"map/iou": fused["iou"], "map/fpr": fused["fpr"], "map/fnr": fused["fnr"],
                  "map/cells": float(accs["iou"].counts.sum())})
        # a layer that never had a value (map.semantic=false) gets no number, not a 0
        for k, a in accs.items():
            if k != "iou" and a.counts.sum():
                r = a.compute()
                m.update({f"map/{k[:-3]}{x}": r[x] for x in ("iou", "fpr", "fnr")})
    return m
