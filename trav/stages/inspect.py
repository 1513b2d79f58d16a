"""``stages=[inspect]``: the first thing to run on a new drive.

A wrong extrinsic or a mis-paired scan silently ruins every label, so for a few frames this
writes ``figures/inspect_<seq>_<frame>.png``: the image with the projected LiDAR points
coloured by range, the image with the footprint of the n future poses, and the BEV with the
points (by height) and the same footprint. It also writes a GT contact sheet when the
dataset has GT, and metrics: ``data/frames``, ``data/sequences``, ``data/frames_with_pose``,
``data/points_in_view`` (mean over inspected frames), ``data/no_return_share`` (the share of
the inspected scans' records that were no-returns, NaN or zero, and were dropped) and, where
per-point and per-pixel labels both exist, ``data/lidar_pixel_label_agreement``.
A frame whose files are bad (a truncated image, a scan of the wrong size) is skipped, as
labeling does: ``data/skipped_frames`` counts them and ``inspect_skipped.json`` lists each
with its reason.

The BEV panel is drawn in the calibration's base frame when it gives ``T_base_lidar``
(gravity-aligned, x forward), else in the LiDAR frame; its axis labels say which. A
sequence's ego mask (the robot's own body) is hatched in magenta on both image panels.
"""

from __future__ import annotations

import json
import logging

import numpy as np
from tqdm import tqdm

from trav.data import Frame, Sequence
from trav.datasets.agreement import lidar_pixel_label_agreement
from trav.errors import ConfigError, DataError
from trav.geometry.footprint import BevGrid, footprint_bev_mask, footprint_image_mask
from trav.geometry.projection import project_points
from trav.geometry.transforms import geometry_points
from trav.io import atomic_write_text
from trav.stages.context import RunContext
from trav.viz import (
    FOOTPRINT_BLUE,
    colorize,
    contact_sheet,
    draw_points,
    ego_overlay,
    mask_outline,
    overlay_gt,
    overlay_mask,
    save_figure,
)

log = logging.getLogger("trav.inspect")


def select_frames(sequences: list[Sequence], num: int, explicit: list[str] | None) -> list[tuple[int, int]]:
    """(sequence position, frame index) pairs: ``explicit`` "seq:idx" strings, else ``num``
    frames spread evenly over the concatenated sequences."""
    if explicit:
        by_name = {s.name: k for k, s in enumerate(sequences)}
        out = []
        for item in explicit:
            name, _, idx = str(item).rpartition(":")
            if name not in by_name:
                raise ConfigError(f"inspect.frames: unknown sequence {name!r} in {item!r}; have {sorted(by_name)}")
            k = by_name[name]
            i = int(idx)
            if not 0 <= i < len(sequences[k]):
                raise ConfigError(f"inspect.frames: {item!r} out of range (sequence has {len(sequences[k])} frames)")
            out.append((k, i))
        return out
    flat = [(k, i) for k, s in enumerate(sequences) for i in range(len(s))]
    if not flat or num <= 0:
        return []
    picks = np.unique(np.linspace(0, len(flat) - 1, min(num, len(flat))).round().astype(int))
    return [flat[p] for p in picks]


def inspect_frame(ctx: RunContext, seq: Sequence, frame: Frame, grid: BevGrid) -> dict[str, float]:
    """Write one inspect figure; return this frame's numbers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    icfg = ctx.cfg.inspect
    calib = frame.calib
    proj = project_points(frame.points, calib, occlusion=bool(icfg.occlusion))
    uv, rng = proj.uv[proj.valid], np.linalg.norm(frame.points[proj.valid, :3], axis=1)
    fp = ctx.footprint()
    h = fp.height_for(calib)  # base frame, then the measured height, then the config
    future = seq.future_poses(frame.index, fp.n_future, fp.horizon_s)
    has_fp = len(future) > 1 and frame.pose is not None
    if has_fp:
        fp_img = footprint_image_mask(frame.pose, future, calib, h=h, r=fp.radius)
        fp_bev = footprint_bev_mask(frame.pose, future, grid, h=h, r=fp.radius,
                                    T_base_lidar=calib.T_base_lidar)
    else:
        fp_img = np.zeros(frame.image.shape[:2], bool)
        fp_bev = np.zeros(grid.shape, bool)

    r_max = float(np.percentile(rng, 95)) if len(rng) else 1.0
    pts_img = draw_points(frame.image, uv, colorize(rng, 0.0, r_max))
    fp_panel = overlay_mask(frame.image, fp_img, FOOTPRINT_BLUE, 0.5)
    if frame.gt is not None:  # GT boundaries, to see whether the footprint stays on traversable ground
        fp_panel[mask_outline(frame.gt == 1, 1)] = (40, 220, 60)
    if frame.ego_mask is not None:  # the robot's body: ignored by labels, losses and metrics
        pts_img, fp_panel = (ego_overlay(p, frame.ego_mask) for p in (pts_img, fp_panel))

    fig, axes = plt.subplots(1, 3, figsize=(18, 5.2), gridspec_kw={"width_ratios": [1.6, 1.6, 1]})
    axes[0].imshow(pts_img)
    axes[0].set_title(f"LiDAR on image ({int(proj.valid.sum())} points in view, colour = range)")
    ranges = matplotlib.cm.ScalarMappable(matplotlib.colors.Normalize(0.0, r_max), cmap="turbo")
    fig.colorbar(ranges, ax=axes[0], orientation="horizontal", fraction=0.05, pad=0.03,
                 label="range from the LiDAR (m); points beyond the 95th percentile get the top colour")
    axes[1].imshow(fp_panel)
    title = f"footprint of {len(future) - 1} future poses (h={h:.2f} m, r={fp.radius:.2f} m)"
    if frame.ego_mask is not None:
        title += ", ego mask magenta"
    axes[1].set_title(title if has_fp else "no footprint (no pose or no future motion)")
    handles = [matplotlib.patches.Patch(color=np.array(FOOTPRINT_BLUE) / 255, alpha=0.6, label="footprint")]
    if frame.gt is not None:
        handles.append(matplotlib.lines.Line2D([], [], color=(40 / 255, 220 / 255, 60 / 255), lw=2,
                                               label="edge of GT traversable"))
    axes[1].legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    # BEV: forward up, left to the left (extent in metres)
    ax = axes[2]
    extent = (grid.y_range[1], grid.y_range[0], grid.x_range[0], grid.x_range[1])
    ax.imshow(np.ma.masked_where(~fp_bev, fp_bev), origin="lower", extent=extent, cmap=matplotlib.colors.ListedColormap(["#1e78ff"]), alpha=0.6, zorder=3)
    pts = geometry_points(frame.points, calib)  # base frame when the calibration has one
    inside = (pts[:, 0] > grid.x_range[0]) & (pts[:, 0] < grid.x_range[1]) & (pts[:, 1] > grid.y_range[0]) & (pts[:, 1] < grid.y_range[1])
    z = pts[inside, 2]
    heights = ax.scatter(pts[inside, 1], pts[inside, 0], c=z, s=0.3, cmap="viridis",
                         vmin=np.percentile(z, 2) if len(z) else 0, vmax=np.percentile(z, 98) if len(z) else 1)
    fig.colorbar(heights, ax=ax, fraction=0.046, pad=0.02, label="height z (m, LiDAR frame)")
    in_view = pts[proj.valid]
    ax.scatter(in_view[:, 1], in_view[:, 0], s=0.2, c="red", alpha=0.15)
    ax.plot([0], [0], marker="^", color="k", markersize=8)
    ax.set_xlim(grid.y_range[1], grid.y_range[0])
    ax.set_ylim(grid.x_range[0], grid.x_range[1])
    ax.set_aspect("equal")
    where = "base frame" if calib.T_base_lidar is not None else "LiDAR frame"
    ax.set_xlabel(f"y (m, left, {where})")
    ax.set_ylabel(f"x (m, forward, {where})")
    ax.set_title(f"BEV ({where}): points by height, in view red, footprint blue")
    for a in axes[:2]:
        a.axis("off")
    fig.suptitle(f"{seq.name} / {frame.frame_id}  (t={frame.timestamp:.2f} s)")
    save_figure(fig, ctx.figures_dir / f"inspect_{frame.key}.png")

    out = {"points_in_view": float(proj.valid.sum()), "no_returns": float(frame.no_returns),
           "records": float(frame.no_returns + len(frame.points))}
    if frame.point_classes is not None and frame.pixel_classes is not None:
        frac, n = lidar_pixel_label_agreement(frame, occlusion=bool(icfg.occlusion))
        if n > 0:
            out["agreement"] = frac
    return out


def run_inspect(ctx: RunContext) -> dict[str, float]:
    icfg = ctx.cfg.inspect
    sequences = ctx.dataset.sequences(str(icfg.split))
    picks = select_frames(sequences, int(icfg.num_frames), list(icfg.frames) if icfg.frames else None)
    picks = ctx.limit(picks)  # smoke run: one frame
    grid = BevGrid(tuple(icfg.bev.x_range), tuple(icfg.bev.y_range), float(icfg.bev.resolution))
    per_frame: list[dict[str, float]] = []
    gt_tiles, gt_titles = [], []
    skipped: dict[str, str] = {}  # frame key -> why: one bad file is a counted skip, not the end
    for k, i in tqdm(picks, desc="inspect", unit="frame"):
        try:
            frame = sequences[k][i]
            per_frame.append(inspect_frame(ctx, sequences[k], frame, grid))
        except (DataError, OSError) as e:
            skipped[sequences[k].key(i)] = str(e)
            log.warning("inspect: frame %s skipped: %s", sequences[k].key(i), e)
    n_sheet = int(icfg.contact_sheet)
    if n_sheet > 0:
        for k, i in ctx.limit(select_frames(sequences, n_sheet, None)):
            try:
                frame = sequences[k][i]
            except (DataError, OSError) as e:
                skipped.setdefault(sequences[k].key(i), str(e))
                continue
            if frame.gt is not None:
                gt_tiles.append(overlay_gt(frame.image, frame.gt))
                gt_titles.append(f"{frame.sequence} / {frame.frame_id}")
        if gt_tiles:
            contact_sheet(gt_tiles, gt_titles, ctx.figures_dir / "gt_contact_sheet.png",
                          title="ground truth: green traversable, red not, untouched ignored")
    n_frames = sum(len(s) for s in sequences)
    metrics = {
        "data/sequences": float(len(sequences)),
        "data/frames": float(n_frames),
        "data/frames_with_pose": float(sum(int(s.pose_valid.sum()) for s in sequences)),
        "data/inspected_frames": float(len(per_frame)),
        "data/skipped_frames": float(len(skipped)),
    }
    if skipped:
        atomic_write_text(ctx.out_dir / "inspect_skipped.json", json.dumps(skipped, indent=2))
        log.warning("inspect: %d frame(s) skipped for data errors, listed in %s", len(skipped),
                    ctx.out_dir / "inspect_skipped.json")
    if per_frame:
        metrics["data/points_in_view"] = float(np.mean([p["points_in_view"] for p in per_frame]))
        records = sum(p["records"] for p in per_frame)
        metrics["data/no_return_share"] = sum(p["no_returns"] for p in per_frame) / max(records, 1.0)
    agree = [p["agreement"] for p in per_frame if "agreement" in p]
    if agree:
        metrics["data/lidar_pixel_label_agreement"] = float(np.mean(agree))
    log.info("inspect wrote %d figures to %s", len(per_frame), ctx.figures_dir)
    return metrics
