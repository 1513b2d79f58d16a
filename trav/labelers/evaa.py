"""``evaa``: the EVAA baseline (Kim et al. 2024, "Learning Semantic Traversability with
Egocentric Video and Automated Annotation Strategy", arXiv 2406.02989), as the seed paper
uses it: SAM prompted with the future footprints over a 3-second horizon, highest-score mask.

EVAA projects where the walker will step during the next three seconds into the current
frame, prompts SAM with those points and keeps SAM's mask as the traversable region; the
network it trains sees that mask as positive (L2 loss) and the rest of the image as negative
(a small-weight L1 loss, since unvisited is not necessarily untraversable).

Our robot version (choices where the robot differs from a walker):

* "footsteps" = the robot's footprint (discs of radius ``r`` on the ground, as for ``ours``)
  along the trajectory poses whose time lies within ``horizon_s`` (3 s) of the frame's
  timestamp (``seq.trajectory.times``, so the horizon is in seconds whatever the pose rate);
* prompts = ``num_prompts`` farthest-point samples of that footprint in the image (the same
  ``K`` as ``ours``, so the two differ only in what the paper adds);
* label = SAM's highest-score multimask candidate: 1 inside, 0 elsewhere (EVAA's negatives);
  no sparse LiDAR label (EVAA uses no LiDAR).
"""

from __future__ import annotations

import numpy as np

from trav.data import Frame, Sequence
from trav.labelers.base import Labeler, LabelResult
from trav.labelers.common import footprint_in_image, fps_prompts, future_trajectory, mask_pixels
from trav.registry import LABELERS


@LABELERS.register("evaa")
class EvaaLabeler(Labeler):
    """SAM on the 3-second future footprint; backends ``segmenter`` and ``footprint``."""

    def __init__(
        self,
        *,
        segmenter,
        footprint,
        horizon_s: float = 3.0,
        num_prompts: int = 25,
        multimask: bool = True,
        min_travel: float = 0.5,
        min_footprint_px: int = 20,
        max_poses: int = 100000,
    ):
        self.segmenter, self.footprint = segmenter, footprint
        self.horizon_s, self.num_prompts, self.multimask = float(horizon_s), int(num_prompts), multimask
        self.min_travel, self.min_footprint_px, self.max_poses = min_travel, min_footprint_px, int(max_poses)

    def label(self, seq: Sequence, frame: Frame) -> LabelResult:
        fpc = self.footprint
        # the horizon, not footprint.n_future, bounds the poses: take them all, then cut by time
        traj = future_trajectory(seq, frame, fpc, n=self.max_poses, horizon_s=self.horizon_s,
                                 min_travel=self.min_travel)
        fp = footprint_in_image(frame, traj, h=fpc.height_for(frame.calib), r=fpc.radius,
                                min_pixels=self.min_footprint_px)
        self.segmenter.set_frame(frame)
        pos = fps_prompts(mask_pixels(fp), self.num_prompts)
        cand = self.segmenter.predict(pos, None, multimask=self.multimask)
        chosen = int(np.argmax(cand.scores))
        debug = {
            "footprint": fp, "pos_prompts": pos, "neg_prompts": np.zeros((0, 2), np.float32),
            "candidates": cand.masks, "scores": cand.scores.astype(np.float32),
            "chosen": np.int64(chosen), "horizon_poses": np.int64(len(traj.poses)),
        }
        return LabelResult(cand.masks[chosen].astype(np.uint8), debug=debug)
