"""Feature similarity to the footprint (TADAP, Alamikkotervo et al. 2023), shared by ``ours``
(the paper's ``M_DINOv2``) and ``ralcf`` (its camera branch).

TADAP takes the mean pre-trained feature (DINOv2) of the image patches under the driven
trajectory as the prototype of the drivable surface and calls every patch similar to it
drivable. We compute:

1. the footprint at feature resolution by area averaging; cells at least half covered are the
   prototype cells (the most covered cells when none reaches half);
2. the prototype = mean of the L2-normalised features of those cells, and the cosine
   similarity of every cell to it, bilinearly upsampled to image pixels
   (:func:`trav.vision.base.upsample_to`);
3. for the binary mask (``ours``), a threshold *relative to the footprint's own similarity*:
   a pixel is similar when its similarity reaches the ``quantile``-th percentile of the
   similarities of the footprint pixels, times ``margin``. (The absolute cosine level of
   "same surface" differs between backbones, images and datasets; the footprint pixels are
   known to be the drivable surface, so their spread calibrates the threshold per frame. The
   paper gives no number for this step: ``quantile`` 1 and ``margin`` 0.6, i.e. "at least 60%
   as similar as all but the 1% least similar footprint pixels", are our choice, picked by
   ``experiments/tune_labeler.py`` on dev worlds that no reported table uses
   (``conf/labeler/ours.yaml`` has the search): a footprint spans several surfaces (path and
   the grass beside it), so its similarity has a long low tail, and higher quantiles cut the
   far, differently textured parts of the same ground.)
4. only the connected components of that mask which touch the footprint are kept (a
   similar-looking but disconnected region, e.g. a distant roof, is not the ground we drive).

RALCF's continuous camera label is ``exp(-((1 - s / max s) / std)^2)`` (their
``cosine_similarity_score``, std 0.5): :func:`ralcf_camera_score`.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from trav.vision.base import upsample_to


def footprint_prototype(feats: torch.Tensor, footprint: np.ndarray, min_cover: float = 0.5) -> torch.Tensor:
    """Mean L2-normalised feature under the footprint.

    Args:
        feats: (C, h, w) float32 features covering the whole image.
        footprint: (H, W) bool footprint in the image (any H, W).
        min_cover: cells whose area is at least this fraction footprint are prototype cells.
    Returns:
        (C,) float32 unit vector.
    """
    C, h, w = feats.shape
    cover = cv2.resize(np.asarray(footprint, np.float32), (w, h), interpolation=cv2.INTER_AREA)
    sel = cover >= min_cover
    if not sel.any():
        sel = cover >= cover.max() * 0.999 if cover.max() > 0 else np.ones_like(cover, bool)
    f = F.normalize(feats.float(), dim=0)
    proto = f[:, torch.from_numpy(sel)].mean(dim=1)
    return F.normalize(proto, dim=0)


def similarity_map(feats: torch.Tensor, footprint: np.ndarray, min_cover: float = 0.5) -> np.ndarray:
    """(H, W) float32 cosine similarity of every pixel's (bilinearly upsampled) cell feature
    to the footprint prototype; (H, W) = ``footprint.shape``."""
    proto = footprint_prototype(feats, footprint, min_cover)
    sim = torch.einsum("chw,c->hw", F.normalize(feats.float(), dim=0), proto)
    H, W = footprint.shape
    return upsample_to(sim[None], (H, W))[0].numpy().astype(np.float32)


def components_touching(mask: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """(H, W) bool: the 8-connected components of ``mask`` that share a pixel with ``seed``."""
    m = np.asarray(mask, np.uint8)
    n, lab = cv2.connectedComponents(m, connectivity=8)
    if n <= 1:
        return m.astype(bool)
    hit = np.zeros(n, bool)
    hit[np.unique(lab[np.asarray(seed, bool) & (m > 0)])] = True
    hit[0] = False
    return hit[lab]


def similarity_mask(
    feats: torch.Tensor,
    footprint: np.ndarray,
    *,
    quantile: float = 1.0,
    margin: float = 0.6,
    min_cover: float = 0.5,
    connected: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """TADAP-style mask of the pixels that look like the footprint (module docstring).

    Args:
        feats: (C, h, w) features. footprint: (H, W) bool.
        quantile: percentile (0-100) of the footprint pixels' own similarity used as threshold.
        margin: multiplies that threshold (< 1 is more permissive).
        connected: keep only components touching the footprint.
    Returns:
        ``(sim (H, W) float32, mask (H, W) bool)``.
    """
    fp = np.asarray(footprint, bool)
    sim = similarity_map(feats, fp, min_cover)
    thr = float(np.percentile(sim[fp], quantile)) * margin if fp.any() else float(sim.max())
    mask = sim >= thr
    if connected:
        mask = components_touching(mask, fp)
    return sim, mask


def ralcf_camera_score(sim: np.ndarray, std: float = 0.5) -> np.ndarray:
    """RALCF's camera label from a cosine-similarity map (H, W): ``exp(-((1 - s/max s)/std)^2)``
    in [0, 1], float32."""
    s = np.asarray(sim, np.float32)
    s = s / max(float(s.max()), 1e-6)
    return np.exp(-(((1.0 - s) / std) ** 2)).astype(np.float32)
