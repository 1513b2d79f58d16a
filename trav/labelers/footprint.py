"""``footprint``: FtFoot's labels (Jeon et al. 2024, "Follow the Footprints", arXiv 2402.15363):
the robot's future footprint in the image, with no dense label expansion.

FtFoot projects discs under the future trajectory poses into the current image
(data_prep/rellis/rellis_foot_print.py: the next 150 poses) and trains on that map as 1, every
other pixel 0 (down-weighted as negatives by its loss, ``loss=ftfoot``). Our version: the
same footprint ``ours`` and ``evaa`` build (discs of the robot's radius ``r`` at ground
height under the next ``n`` poses, ``dataset.footprint``); the non-footprint pixels get
``negative_value`` (0, FtFoot's; 255 turns them into "unknown"). No segmenter, no features.
"""

from __future__ import annotations

import numpy as np

from trav.data import Frame, Sequence
from trav.labelers.base import Labeler, LabelResult
from trav.labelers.common import footprint_in_image, future_trajectory
from trav.registry import LABELERS


@LABELERS.register("footprint")
class FootprintLabeler(Labeler):
    """The future footprint = 1, the rest ``negative_value``; backend ``footprint`` only.

    Args:
        footprint: the robot's footprint (:class:`trav.stages.context.Footprint`: h, r, n).
        horizon_s: optional cut of the future poses in seconds (null: the ``n`` poses only).
        negative_value: label of the pixels outside the footprint (0 or 255).
        min_travel, min_footprint_px: frames with less future motion / fewer footprint pixels
            in view are skipped (as for the other labelers).
    """

    def __init__(self, *, footprint, horizon_s: float | None = None, negative_value: int = 0,
                 min_travel: float = 0.5, min_footprint_px: int = 20):
        if int(negative_value) not in (0, 255):
            raise ValueError(f"negative_value must be 0 or 255, got {negative_value}")
        self.footprint = footprint
        self.horizon_s = None if horizon_s is None else float(horizon_s)
        self.negative_value = int(negative_value)
        self.min_travel, self.min_footprint_px = float(min_travel), int(min_footprint_px)

    def label(self, seq: Sequence, frame: Frame) -> LabelResult:
        fpc = self.footprint
        traj = future_trajectory(seq, frame, fpc, horizon_s=self.horizon_s, min_travel=self.min_travel)
        fp = footprint_in_image(frame, traj, h=fpc.height_for(frame.calib), r=fpc.radius,
                                min_pixels=self.min_footprint_px)
        dense = np.full(fp.shape, self.negative_value, np.uint8)
        dense[fp] = 1
        return LabelResult(dense, debug={"footprint": fp, "horizon_poses": np.int64(len(traj.poses))})
