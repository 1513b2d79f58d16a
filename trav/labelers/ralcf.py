"""``ralcf``: the RALCF baseline (Alamikkotervo et al. 2024, "Trajectory-based road
autolabeling with lidar-camera fusion in winter conditions", code:
github.com/eerik98/lidar-camera-road-autolabeling), as the seed paper compares against it.

RALCF labels the road from the driven trajectory twice and fuses:

* camera branch (TADAP): cosine similarity of every patch's pre-trained feature to the mean
  feature under the trajectory, mapped to ``exp(-((1 - s / max s) / std)^2)`` (std 0.5);
* LiDAR branch: per-point height and gradient scores against the trajectory (their std 0.1 m
  and 0.05 m; our ring-free adaptation in :func:`trav.labelers.geometric.ralcf_point_scores`),
  projected into the image and linearly interpolated between the projected points
  (``scipy.interpolate.griddata`` as theirs). They add the two front-wheel contact points as
  certain road (score 1) to anchor the interpolation near the vehicle; we add ``num_prompts``
  farthest-point samples of the footprint in the image instead. As theirs, every row above
  the topmost row where the interpolation reaches 1 is left undefined (NaN);
* fusion: the mean of the two where both are defined, else the defined one;
* a dense CRF on the fused soft label, argmax -> the binary label (:mod:`trav.labelers.crf`).

Dense label: 1 / 0 from the CRF. No sparse LiDAR label (RALCF defines none).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import LinearNDInterpolator

from trav.data import Frame, Sequence
from trav.geometry import geometry_points
from trav.labelers.base import Labeler, LabelResult
from trav.labelers.common import (
    footprint_in_image,
    fps_prompts,
    future_trajectory,
    mask_pixels,
    points_in_footprint_bev,
    project_scan,
)
from trav.labelers.crf import dense_crf
from trav.labelers.geometric import ralcf_point_scores
from trav.labelers.similarity import ralcf_camera_score, similarity_map
from trav.registry import LABELERS


def interpolate_scores(uv: np.ndarray, values: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Linear interpolation of point scores over the image (RALCF's ``interpolate``).

    Args:
        uv: (N, 2) pixel ``(u, v)``; values: (N,) float (NaN points are dropped).
        shape: (H, W).
    Returns:
        (H, W) float32; NaN outside the points' convex hull and above the topmost row where
        the interpolation reaches 1 (RALCF: nothing above the last certain road pixel).
    """
    H, W = shape
    out = np.full((H, W), np.nan, np.float32)
    ok = np.isfinite(values) & np.isfinite(uv).all(axis=1)
    if ok.sum() < 3:
        return out
    pts, val = uv[ok].astype(np.float64), values[ok].astype(np.float64)
    try:
        f = LinearNDInterpolator(pts, val)
    except Exception:  # degenerate (collinear) point set: nothing to interpolate
        return out
    # evaluate only inside the points' bounding box (outside the hull is NaN anyway)
    u0, v0 = np.floor(pts.min(0)).astype(int).clip(0, [W - 1, H - 1])
    u1, v1 = np.ceil(pts.max(0)).astype(int).clip(0, [W - 1, H - 1])
    vv, uu = np.mgrid[v0 : v1 + 1, u0 : u1 + 1]
    out[v0 : v1 + 1, u0 : u1 + 1] = f(uu, vv).astype(np.float32)
    rows = np.flatnonzero(np.nanmax(np.where(np.isnan(out), -1, out), axis=1) >= 1 - 1e-6)
    out[: rows[0] if len(rows) else H] = np.nan
    return out


def fuse_mean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean of two (H, W) soft labels where both are finite, the finite one elsewhere (NaN
    where neither is): RALCF's ``nanmean(..., require_both=False)``."""
    s = np.stack([a, b]).astype(np.float32)
    n = np.isfinite(s).sum(0)
    tot = np.nansum(s, axis=0)
    return np.where(n > 0, tot / np.maximum(n, 1), np.nan).astype(np.float32)


@LABELERS.register("ralcf")
class RalcfLabeler(Labeler):
    """Camera (feature similarity) + LiDAR (interpolated geometry) -> mean -> dense CRF.
    Backends: ``features`` and ``footprint``."""

    def __init__(
        self,
        *,
        features,
        footprint,
        camera_std: float = 0.5,
        height_std: float = 0.1,
        gradient_std: float = 0.05,
        tau: float = 90.0,
        num_prompts: int = 25,
        crf_iters: int = 10,
        crf_pos_w: float = 3.0,
        crf_pos_xy_std: float = 5.0,
        crf_bi_w: float = 4.0,
        crf_bi_xy_std: float = 25.0,
        crf_bi_rgb_std: float = 3.0,
        crf_backend: str = "auto",
        reference_width: int = 1408,
        min_travel: float = 0.5,
        min_footprint_px: int = 20,
        occlusion: bool = True,
        step_cell: float = 0.2,
        step_neighbourhood: int = 1,
        max_range: float = 80.0,
    ):
        self.features, self.footprint = features, footprint
        self.camera_std, self.height_std, self.gradient_std, self.tau = camera_std, height_std, gradient_std, tau
        self.num_prompts = int(num_prompts)
        self.crf = {"n_iter": crf_iters, "pos_w": crf_pos_w, "pos_xy_std": crf_pos_xy_std, "bi_w": crf_bi_w,
                    "bi_xy_std": crf_bi_xy_std, "bi_rgb_std": crf_bi_rgb_std, "backend": crf_backend}
        self.reference_width = int(reference_width)
        self.min_travel, self.min_footprint_px, self.occlusion = min_travel, min_footprint_px, occlusion
        self.step = {"cell": step_cell, "neighbourhood": step_neighbourhood, "max_range": max_range}

    def label(self, seq: Sequence, frame: Frame) -> LabelResult:
        fpc = self.footprint
        h, r = fpc.height_for(frame.calib), fpc.radius
        traj = future_trajectory(seq, frame, fpc, min_travel=self.min_travel)
        fp = footprint_in_image(frame, traj, h=h, r=r, min_pixels=self.min_footprint_px)
        proj = project_scan(frame, occlusion=self.occlusion)
        H, W = fp.shape

        camera = ralcf_camera_score(similarity_map(self.features(frame.image), fp), self.camera_std)

        in_fp = points_in_footprint_bev(frame, traj, h=h, r=r)
        pts = ralcf_point_scores(geometry_points(frame.points, frame.calib), in_fp, traj.poses,
                                 frame.pose, h=h, height_std=self.height_std,
                                 gradient_std=self.gradient_std, tau=self.tau,
                                 T_base_lidar=frame.calib.T_base_lidar, **self.step)
        anchors = fps_prompts(mask_pixels(fp), self.num_prompts)
        uv = np.concatenate([proj.uv[proj.valid], anchors])
        val = np.concatenate([pts[proj.valid], np.ones(len(anchors))])
        lidar = interpolate_scores(uv, val, (H, W))

        fused = fuse_mean(lidar, camera)
        # RALCF's CRF kernel widths are pixels of their images (KITTI-360: 1408 px wide, the
        # default reference_width); scale them so another image size keeps the same extent
        s = W / self.reference_width
        crf = dict(self.crf, pos_xy_std=self.crf["pos_xy_std"] * s, bi_xy_std=self.crf["bi_xy_std"] * s)
        post = dense_crf(frame.image, np.nan_to_num(fused, nan=0.0), **crf)
        dense = (post > 0.5).astype(np.uint8)
        debug = {
            "footprint": fp, "pos_prompts": anchors, "neg_prompts": np.zeros((0, 2), np.float32),
            "candidates": np.stack([np.nan_to_num(fused, nan=0.0) > 0.5, dense.astype(bool)]),
            "chosen": np.int64(1), "camera_score": camera, "lidar_score": lidar, "fused": fused,
        }
        return LabelResult(dense, debug=debug)
