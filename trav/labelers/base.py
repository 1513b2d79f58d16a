"""The Labeler contract: one frame (with its sequence, for the future poses) -> LabelResult."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from trav.data import Frame, Sequence


class SkipFrame(Exception):
    """Raised by a labeler for a frame it cannot label; the message is the recorded reason
    (e.g. "no pose", "no future motion", "no points in view")."""


@dataclass
class LabelResult:
    """What a labeler makes of one frame.

    Attributes:
        dense: (H, W) uint8 dense label: 1 traversable, 0 not, 255 no decision.
        sparse_uv: (M, 2) float32 pixel coords ``(u, v)`` of the sparse LiDAR labels
            (the prompt candidates, paper Sec. III-A-4).
        sparse_labels: (M,) uint8 0/1 labels of those points.
        debug: intermediate products worth a picture, all optional: ``footprint`` (H, W) bool,
            ``pos_prompts`` (K, 2) / ``neg_prompts`` (K, 2) float32 pixels, ``candidates``
            (C, H, W) bool, ``scores`` (C,) float32, ``chosen`` () int64, plus method-specific
            maps (e.g. ``sem_mask``, ``t_geo_uv``); arrays only, so they store in an ``.npz``.
    """

    dense: np.ndarray
    sparse_uv: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))
    sparse_labels: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    debug: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.dense = np.asarray(self.dense, dtype=np.uint8)
        self.sparse_uv = np.asarray(self.sparse_uv, dtype=np.float32).reshape(-1, 2)
        self.sparse_labels = np.asarray(self.sparse_labels, dtype=np.uint8).ravel()
        if self.dense.ndim != 2:
            raise ValueError(f"LabelResult.dense must be (H, W), got {self.dense.shape}")
        if len(self.sparse_uv) != len(self.sparse_labels):
            raise ValueError(
                f"{len(self.sparse_uv)} sparse points but {len(self.sparse_labels)} sparse labels"
            )


    def without_ego(self, ego: np.ndarray | None) -> LabelResult:
        """This result with the robot's own body ignored: ``dense`` 255 on ``ego`` ((H, W)
        bool, :attr:`trav.data.Frame.ego_mask`) and the sparse labels that fall on it dropped.
        Returns ``self`` unchanged when ``ego`` is None."""
        if ego is None:
            return self
        ego = np.asarray(ego, bool)
        if ego.shape != self.dense.shape:
            raise ValueError(f"ego mask {ego.shape} and dense label {self.dense.shape} differ in size")
        dense = np.where(ego, np.uint8(255), self.dense).astype(np.uint8)
        H, W = ego.shape
        c = np.clip(np.rint(self.sparse_uv[:, 0]).astype(np.int64), 0, W - 1)
        r = np.clip(np.rint(self.sparse_uv[:, 1]).astype(np.int64), 0, H - 1)
        keep = ~ego[r, c]
        return LabelResult(dense, self.sparse_uv[keep], self.sparse_labels[keep], self.debug)


class Labeler(ABC):
    """Base of every registered labeler. Constructor kwargs come from ``conf/labeler/<name>.yaml``;
    the run passes the robot's footprint (``footprint``: trav.stages.context.Footprint) too."""

    @abstractmethod
    def label(self, seq: Sequence, frame: Frame) -> LabelResult:
        """Label ``frame`` (= ``seq[frame.index]``); raise :class:`SkipFrame` with a reason when
        the frame cannot be labelled."""
