"""``ours``: the paper's automatic traversability labeling (Sec. III-A).

Per frame (numbers: conf/labeler/ours.yaml, with the paper's symbols):

1. footprint: the union of the robot's discs (radius ``r``, sensor height ``h``) over the
   ``n`` future poses, in the image and in the current BEV (:mod:`trav.labelers.common`);
2. semantic branch: SAM prompted with ``K`` farthest-point samples of the footprint gives
   ``M_SAM`` (its highest-score candidate); the TADAP similarity mask gives ``M_DINO``;
   ``M_sem = M_DINO`` if ``|M_SAM| <= lambda_a |M_DINO|`` (SAM over-segmented) else
   ``M_SAM & M_DINO``;
3. geometric branch: per-point step / slope -> ``T_geo`` against the ``tau``-percentile
   baseline of the points in the BEV footprint (in the calibration's gravity-aligned base
   frame when it gives ``T_base_lidar``, else in the LiDAR frame); a point's step is its own
   height above the lowest point of its neighbourhood (``step_rule="point"``, the paper's
   "directly on each point"; ``"block"``: the neighbourhood's max - min, the same for every
   point of a cell, so the ground beside an obstacle takes the obstacle's step);
4. refined prompt candidates: ``P+`` = projected points with ``T_geo > tau_pos`` inside
   ``M_sem``, minus those within ``delta`` pixels of a point with ``T_geo < tau_neg``
   (occlusion edges); ``P-`` = points with ``T_geo < tau_neg`` inside ``M_SAM`` dilated by a
   disc of radius ``dilation`` pixels, minus those on the footprint;
5. FPS to ``K`` positive and ``K`` negative prompts, SAM multimask, and retrieval: the
   candidate with the lowest mean activation over ``P-``.

The dense label is the retrieved mask (1 inside, 0 outside); the sparse LiDAR label is
``P+`` (1) and ``P-`` (0), all candidates (before FPS), as the paper keeps them.

Ablations (conf/ablation/): ``refined_prompts=False`` (w/o RP) prompts the final SAM call
with the footprint prompts only (no negative prompts); ``retrieval="highest_score"`` (w/o RS)
keeps SAM's highest-score candidate. Everything else, including the sparse label, is unchanged.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from trav.data import Frame, Sequence
from trav.geometry import geometry_points, pixel_lookup
from trav.geometry.terrain import STEP_RULES
from trav.labelers.base import Labeler, LabelResult
from trav.labelers.common import (
    choose_candidate,
    disk_dilate,
    footprint_in_image,
    fps_prompts,
    future_trajectory,
    mask_pixels,
    points_in_footprint_bev,
    project_scan,
    scaled_px,
)
from trav.labelers.geometric import ours_point_scores
from trav.labelers.similarity import similarity_mask
from trav.registry import LABELERS

RETRIEVALS = ("lowest_negative_activation", "highest_score")


@LABELERS.register("ours")
class OursLabeler(Labeler):
    """The paper's pipeline. Backends: ``segmenter`` (PromptableSegmenter), ``features``
    (FeatureBackbone), ``footprint`` (trav.stages.context.Footprint); all other keyword
    arguments are the method's parameters (module docstring, conf/labeler/ours.yaml)."""

    def __init__(
        self,
        *,
        segmenter,
        features,
        footprint,
        num_prompts: int = 25,
        tau: float = 80.0,
        tau_pos: float = 0.9,
        tau_neg: float = 0.1,
        lambda_a: float = 0.8,
        c_step: float = 0.1,
        c_slope: float = 0.15,
        w_step: float = 0.5,
        w_slope: float = 0.5,
        dilation_radius_px: float = 100.0,
        delta_px: float = 100.0,
        reference_width: int = 1920,
        refined_prompts: bool = True,
        retrieval: str = "lowest_negative_activation",
        multimask: bool = True,
        sim_quantile: float = 1.0,
        sim_margin: float = 0.6,
        min_travel: float = 0.5,
        min_footprint_px: int = 20,
        occlusion: bool = True,
        step_cell: float = 0.2,
        step_neighbourhood: int = 1,
        max_range: float = 80.0,
        step_rule: str = "point",
    ):
        if retrieval not in RETRIEVALS:
            raise ValueError(f"retrieval must be one of {RETRIEVALS}, got {retrieval!r}")
        if step_rule not in STEP_RULES:
            raise ValueError(f"step_rule must be one of {STEP_RULES}, got {step_rule!r}")
        self.segmenter, self.features, self.footprint = segmenter, features, footprint
        self.num_prompts = int(num_prompts)
        self.tau, self.tau_pos, self.tau_neg, self.lambda_a = tau, tau_pos, tau_neg, lambda_a
        self.geo = {"c_step": c_step, "c_slope": c_slope, "w_step": w_step, "w_slope": w_slope,
                    "cell": step_cell, "neighbourhood": step_neighbourhood, "max_range": max_range,
                    "step_rule": step_rule}
        self.dilation_radius_px, self.delta_px = dilation_radius_px, delta_px
        self.reference_width = int(reference_width)
        self.refined_prompts, self.retrieval, self.multimask = bool(refined_prompts), retrieval, multimask
        self.sim_quantile, self.sim_margin = sim_quantile, sim_margin
        self.min_travel, self.min_footprint_px, self.occlusion = min_travel, min_footprint_px, occlusion

    # -- the steps, each small enough to test on its own ------------------------------------

    def semantic_mask(self, sam_fp: np.ndarray, sim_mask: np.ndarray) -> np.ndarray:
        """Paper's M_sem from the footprint-prompted SAM mask and the similarity mask."""
        if sam_fp.sum() <= self.lambda_a * sim_mask.sum():
            return sim_mask.copy()  # SAM over-segmented: fall back to the similarity mask
        return sam_fp & sim_mask

    def prompt_candidates(self, uv: np.ndarray, t: np.ndarray, sem: np.ndarray, sam_fp: np.ndarray,
                          fp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(P+ (A, 2), P- (B, 2))`` float32 pixels from the valid projected points ``uv``
        (N, 2) with scores ``t`` (N,) (NaN: neither) and the (H, W) masks."""
        W = sem.shape[1]
        fin = np.isfinite(t)
        neg = fin & (t < self.tau_neg)
        pos = fin & (t > self.tau_pos) & pixel_lookup(sem, uv)
        if pos.any() and neg.any():
            # occlusion edges: a "ground" point seen right next to an obstacle point may be
            # the ground behind it, or the obstacle's foot
            d, _ = cKDTree(uv[neg]).query(uv[pos], k=1)
            keep = d > scaled_px(self.delta_px, W, self.reference_width)
            pos[np.flatnonzero(pos)[~keep]] = False
        dil = disk_dilate(sam_fp, scaled_px(self.dilation_radius_px, W, self.reference_width))
        neg &= pixel_lookup(dil, uv) & ~pixel_lookup(fp, uv)
        return uv[pos].astype(np.float32), uv[neg].astype(np.float32)

    def label(self, seq: Sequence, frame: Frame) -> LabelResult:
        fpc = self.footprint
        h, r = fpc.height_for(frame.calib), fpc.radius
        traj = future_trajectory(seq, frame, fpc, min_travel=self.min_travel)
        fp = footprint_in_image(frame, traj, h=h, r=r, min_pixels=self.min_footprint_px)
        proj = project_scan(frame, occlusion=self.occlusion)
        in_fp = points_in_footprint_bev(frame, traj, h=h, r=r)
        geo = ours_point_scores(geometry_points(frame.points, frame.calib), in_fp, tau=self.tau, **self.geo)
        uv = proj.uv[proj.valid]
        t = np.asarray(geo["t_geo"])[proj.valid]

        K = self.num_prompts
        self.segmenter.set_frame(frame)  # once: both SAM calls reuse the encoding
        fp_prompts = fps_prompts(mask_pixels(fp), K)
        cand_fp = self.segmenter.predict(fp_prompts, None, multimask=self.multimask)
        sam_fp = cand_fp.masks[int(np.argmax(cand_fp.scores))]
        sim, sim_m = similarity_mask(self.features(frame.image), fp, quantile=self.sim_quantile,
                                     margin=self.sim_margin)
        sem = self.semantic_mask(sam_fp, sim_m)
        p_pos, p_neg = self.prompt_candidates(uv, t, sem, sam_fp, fp)

        if self.refined_prompts:
            pos = fps_prompts(p_pos, K) if len(p_pos) else fp_prompts
            neg = fps_prompts(p_neg, K)
            cand = self.segmenter.predict(pos, neg, multimask=self.multimask)
        else:  # w/o RP: the footprint prompts alone
            pos, neg, cand = fp_prompts, np.zeros((0, 2), np.float32), cand_fp
        chosen = choose_candidate(cand, p_neg, self.retrieval)

        sparse_uv = np.concatenate([p_pos, p_neg])
        sparse_lab = np.concatenate([np.ones(len(p_pos), np.uint8), np.zeros(len(p_neg), np.uint8)])
        debug = {
            "footprint": fp, "pos_prompts": pos, "neg_prompts": neg,
            "candidates": cand.masks, "scores": cand.scores.astype(np.float32),
            "chosen": np.int64(chosen), "sam_fp_mask": sam_fp, "sim_mask": sim_m, "sem_mask": sem,
            "similarity": sim, "b_step": np.float64(geo["b_step"]), "b_slope": np.float64(geo["b_slope"]),
        }
        return LabelResult(cand.masks[chosen].astype(np.uint8), sparse_uv, sparse_lab, debug)
