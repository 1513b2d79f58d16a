"""The two vision contracts the labelers program against.

**PromptableSegmenter** (SAM-like, paper Sec. III-A): set a frame's image once, then ask for
masks from point prompts as many times as the labeler likes::

    seg.set_image(image)                        # (H, W, 3) uint8 RGB; the expensive pass
    seg.set_frame(frame)                        # the same from a Frame (what labelers call)
    cand = seg.predict(pos_uv, neg_uv)          # cheap; call it once per prompt set
    cand.masks   # (M, H, W) bool     candidate masks at image resolution (M = 3 with multimask)
    cand.scores  # (M,)      float32  the segmenter's own quality estimate (SAM: predicted IoU)
    cand.logits  # (M, H, W) float32  activation map; > 0 means inside, masks == logits > 0

Prompts are pixel coordinates ``(u, v)`` = (column, row) of the image given to ``set_image``,
float, (P, 2) / (Q, 2) (either may be empty, not both). The paper's label retrieval picks the
candidate with the lowest mean activation over the negative points:
``cand.mean_activation(neg_uv)`` (nearest pixel, clipped to the image) computes exactly that.

**FeatureBackbone**: ``feats = backbone(image)``: (H, W, 3) uint8 RGB -> (C, h, w) float32 torch
tensor on the CPU covering the whole image, cell (i, j) centred on pixel
``((j + 0.5) * W / w, (i + 0.5) * H / h)``; ``upsample_to(feats, (H, W))`` maps it back to the
image grid bilinearly with that same convention. ``backbone.stride`` is the network's nominal
stride in input pixels (an input may be resized first, so use ``h, w`` for geometry).

Both count how many times an image went through their network in ``image_passes`` (the
labeling benchmark reports passes per frame: SAM encoder once, feature backbone once).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F


def resolve_device(device: str | torch.device = "auto") -> torch.device:
    """``"auto"`` -> CUDA when available, else CPU; anything else is passed to torch.device."""
    if str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def check_image(image: np.ndarray) -> np.ndarray:
    """Validate an (H, W, 3) uint8 RGB image; returns it C-contiguous."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 RGB image, got {image.shape} {image.dtype}")
    return np.ascontiguousarray(image)


def as_points(xy, name: str) -> np.ndarray:
    """Prompt points as a (K, 2) float32 array of pixel (u, v); None or [] -> (0, 2)."""
    if xy is None:
        return np.zeros((0, 2), np.float32)
    xy = np.asarray(xy, dtype=np.float32).reshape(-1, 2)
    if not np.isfinite(xy).all():
        raise ValueError(f"{name} prompt points contain NaN or inf")
    return xy


@dataclass
class Candidates:
    """Candidate masks for one prompt set.

    Attributes:
        masks: (M, H, W) bool, ``masks == logits > 0``.
        scores: (M,) float32 quality estimate, higher is better (SAM: predicted IoU; the
            weight-free segmenter: stability x prompt consistency, both in [0, 1]).
        logits: (M, H, W) float32 per-pixel activation at image resolution, > 0 inside.
    """

    masks: np.ndarray
    scores: np.ndarray
    logits: np.ndarray

    def __post_init__(self) -> None:
        M, H, W = self.logits.shape
        if self.masks.shape != (M, H, W) or self.scores.shape != (M,):
            raise ValueError(
                f"inconsistent candidates: masks {self.masks.shape}, scores {self.scores.shape}, "
                f"logits {self.logits.shape}"
            )

    def __len__(self) -> int:
        return len(self.scores)

    def activation_at(self, uv) -> np.ndarray:
        """(M, K) float32 activation of every candidate at pixels ``uv`` (K, 2) (u, v), taken at
        the nearest pixel and clipped to the image."""
        uv = as_points(uv, "query")
        _, H, W = self.logits.shape
        u = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, W - 1)
        v = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, H - 1)
        return self.logits[:, v, u]

    def mean_activation(self, uv) -> np.ndarray:
        """(M,) mean activation over the points ``uv`` (paper Eq. for M*: argmin of this over
        the negative prompts); NaN for every candidate when ``uv`` is empty."""
        a = self.activation_at(uv)
        if a.shape[1] == 0:
            return np.full(len(self), np.nan, np.float32)
        return a.mean(axis=1)


class PromptableSegmenter(ABC):
    """Point-promptable, multi-candidate segmenter. See the module docstring for the contract.

    Subclasses implement :meth:`_encode` (the per-frame work, counted in ``image_passes``) and
    :meth:`_predict`. ``set_image`` skips the encoding when given the same image again, so a
    labeler that calls it per prompt set still encodes each frame once.
    """

    image_passes: int = 0

    def __init__(self) -> None:
        self.image_passes = 0
        self._image: np.ndarray | None = None

    @property
    def image_size(self) -> tuple[int, int]:
        """(H, W) of the current image."""
        if self._image is None:
            raise RuntimeError("call set_image(image) before predict()")
        return self._image.shape[:2]

    def set_image(self, image: np.ndarray) -> None:
        """Encode ``image`` (H, W, 3) uint8 RGB for the following ``predict`` calls."""
        image = check_image(image)
        if self._image is not None and self._image.shape == image.shape and np.array_equal(
            self._image, image
        ):
            return  # same frame again: its encoding is still valid
        self._image = image.copy()
        self.image_passes += 1
        self._encode(image)

    def set_frame(self, frame) -> None:
        """:meth:`set_image` of a :class:`~trav.data.Frame`'s image; a segmenter that reads
        more of the frame (the oracle reads its class image) overrides this. Labelers call it."""
        self.set_image(frame.image)

    def predict(self, pos_xy, neg_xy=None, *, multimask: bool = True) -> Candidates:
        """Candidates from positive ``pos_xy`` (P, 2) and negative ``neg_xy`` (Q, 2) pixel
        (u, v) prompts; 3 candidates with ``multimask`` (fine to coarse), else 1."""
        pos, neg = as_points(pos_xy, "positive"), as_points(neg_xy, "negative")
        if len(pos) + len(neg) == 0:
            raise ValueError("predict() needs at least one positive or negative point")
        if self._image is None:
            raise RuntimeError("call set_image(image) before predict()")
        return self._predict(pos, neg, multimask)

    @abstractmethod
    def _encode(self, image: np.ndarray) -> None: ...

    @abstractmethod
    def _predict(self, pos: np.ndarray, neg: np.ndarray, multimask: bool) -> Candidates: ...


class FeatureBackbone(ABC):
    """Dense features: (H, W, 3) uint8 RGB -> (C, h, w) float32 CPU tensor (module docstring)."""

    stride: int = 1
    channels: int = 0
    image_passes: int = 0

    def __call__(self, image: np.ndarray) -> torch.Tensor:
        image = check_image(image)
        self.image_passes += 1
        with torch.no_grad():  # not inference_mode: callers may edit the result in place
            feats = self._features(image)
        return feats.float().cpu().contiguous()

    @abstractmethod
    def _features(self, image: np.ndarray) -> torch.Tensor:
        """(C, h, w) features of one image, any device."""


def upsample_to(feats: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Bilinear (C, h, w) -> (C, H, W), cell centres mapped as in the module docstring
    (``align_corners=False``). ``size`` is (H, W)."""
    return F.interpolate(feats[None], size=tuple(size), mode="bilinear", align_corners=False)[0]


def imagenet_tensor(
    image: np.ndarray, size_hw: tuple[int, int], mean, std, device: torch.device
) -> torch.Tensor:
    """(H, W, 3) uint8 RGB -> (1, 3, h, w) float32 normalised tensor resized to ``size_hw``."""
    x = torch.from_numpy(image).to(device).permute(2, 0, 1)[None].float() / 255.0
    if tuple(x.shape[-2:]) != tuple(size_hw):
        x = F.interpolate(x, size=tuple(size_hw), mode="bilinear", align_corners=False,
                          antialias=True)
    m = torch.tensor(mean, device=device).view(1, 3, 1, 1)
    s = torch.tensor(std, device=device).view(1, 3, 1, 1)
    return (x - m) / s
