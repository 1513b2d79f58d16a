"""What the predictor hands the map (and the ``predict`` stage writes)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Prediction:
    """The network's traversability for one frame, at the camera's own resolution.

    Attributes:
        prob: (H, W) float32 per-pixel probability of "traversable" in [0, 1], at the frame's
            image size (``calib.image_size``), not the network's input size.
        point_prob: (N,) float32, aligned row for row with the frame's raw scan
            (``frame.points``, NaN records included): the probability sampled at each point's
            projected pixel, NaN for points that do not project into the image (behind the
            camera, outside the field of view, or non-finite) and for points hidden behind
            nearer ones on the same pixel (the z-buffer of the LiDAR input's occlusion test:
            only the visible point samples the probability).
        threshold: the decision threshold that goes with this network (the best-F1 threshold
            the eval stage stored in the checkpoint, else 0.5).
        points_in_view: how many scan points project into the image (0 still gives a
            prediction: the LiDAR input is then empty).
        weights: the version of the network that made it: the ``weight_version`` attribute
            an :class:`~trav.deploy.online.OnlineLearner` hand-over puts on the model (the
            learner's step count then), 0 for the network as loaded.
    """

    prob: np.ndarray
    point_prob: np.ndarray
    threshold: float = 0.5
    points_in_view: int = 0
    weights: int = 0

    def __post_init__(self) -> None:
        if self.prob.ndim != 2:
            raise ValueError(f"Prediction.prob must be (H, W), got shape {self.prob.shape}")
        if self.point_prob.ndim != 1:
            raise ValueError(f"Prediction.point_prob must be (N,), got shape {self.point_prob.shape}")

    @property
    def mask(self) -> np.ndarray:
        """(H, W) bool: traversable at :attr:`threshold`."""
        return self.prob >= self.threshold
