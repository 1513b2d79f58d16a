"""An oracle segmenter: SAM's multimask answers made from the ground-truth class image.

**An analysis tool, not a labeler backend: it reads the GT.** With it, a label's quality
depends on the labeling logic alone (footprint prompts, the semantic mask, refined prompts,
retrieval), so comparing ``segmenter=opencv`` (the weight-free stand-in), ``segmenter=oracle``
and ``segmenter=oracle segmenter.noise.*`` (a degraded oracle) tells whether a method wins or
loses through its logic or through its segmenter. A number made with it is never a result of
the method; the tables mark its rows with the segmenter.

Regions are the connected components (``connectivity`` 4 or 8) of the frame's per-pixel class
image (:attr:`trav.data.Frame.pixel_classes`; the synthetic worlds, RELLIS-3D's label images).
For positive prompts ``pos`` and negative prompts ``neg`` the three candidates grow like SAM's
(fine to coarse):

1. the regions under the positive points;
2. those grown through neighbouring regions of the same class: any region of a seed's class
   with a pixel within ``grow_px`` pixels of the mask joins it (a gap of ``grow_px - 1``
   pixels is crossed), repeated until nothing joins (a trail split by a thin rut of another
   class is one mask again);
3. every region of the classes the positive points hit.

Each candidate leaves out the regions that hold a negative point. Its score ranks them as
SAM's predicted IoU would for a prompt set it finds consistent: ``(share of positives inside)
x (1 - share of negatives inside)``, minus ``0.02 x k`` for candidate ``k`` so that the finer
candidate wins a tie. Its logits are the signed distance to the mask's border in pixels
(positive inside), so the retrieval's mean activation over the negatives grades the
candidates by how far the negatives lie outside.

**Degraded oracle** (``noise``): before the candidates are built, each region is merged with a
random neighbouring region with probability ``merge`` and cut in two along a random straight
line with probability ``split``; afterwards every mask's border moves by a smooth random field
of up to ``jitter_px`` pixels. The draws are seeded by ``noise.seed`` and the frame's image,
so a frame gets the same degradation in every run.
"""

from __future__ import annotations

import hashlib

import cv2
import numpy as np
from scipy import ndimage

from trav.errors import DataError
from trav.geometry.projection import pixel_lookup
from trav.registry import SEGMENTERS
from trav.vision.base import Candidates, PromptableSegmenter


def class_regions(classes: np.ndarray, connectivity: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Connected components of a class image.

    Args:
        classes: (H, W) integer class ids.
        connectivity: 4 or 8.
    Returns:
        ``(regions (H, W) int32 ids 0..R-1, region_class (R,) int64)``.
    """
    structure = ndimage.generate_binary_structure(2, 1 if connectivity == 4 else 2)
    regions = np.zeros(classes.shape, np.int32)
    region_class: list[int] = []
    for c in np.unique(classes):
        lab, n = ndimage.label(classes == c, structure=structure)
        inside = lab > 0
        regions[inside] = lab[inside] - 1 + len(region_class)
        region_class += [int(c)] * n
    return regions, np.asarray(region_class, np.int64)


def adjacency(regions: np.ndarray, n: int) -> list[set[int]]:
    """The regions each region touches (4-neighbourhood), as sets of region ids."""
    adj: list[set[int]] = [set() for _ in range(n)]
    for a, b in ((regions[:, :-1], regions[:, 1:]), (regions[:-1], regions[1:])):
        diff = a != b
        for i, j in set(zip(a[diff].tolist(), b[diff].tolist(), strict=True)):
            adj[i].add(j)
            adj[j].add(i)
    return adj


def signed_distance(mask: np.ndarray) -> np.ndarray:
    """(H, W) float32 distance in pixels to the mask's border, positive inside, negative outside."""
    m = mask.astype(np.uint8)
    inside = cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    outside = cv2.distanceTransform(1 - m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.where(mask, inside, -outside).astype(np.float32)


@SEGMENTERS.register("oracle")
class OracleSegmenter(PromptableSegmenter):
    """Multimask answers from the GT regions (see the module docstring: it reads the GT).

    Args:
        connectivity: 4 or 8, of the class image's connected components.
        grow_px: gap, px, across which candidate 2 takes in regions of a seed's class.
        noise: the degraded oracle's ``{"jitter_px", "merge", "split", "seed"}``.
        single_index: the candidate returned when ``multimask=False``.
    """

    def __init__(self, *, connectivity: int = 4, grow_px: int = 3, noise: dict | None = None,
                 single_index: int = 1):
        super().__init__()
        if connectivity not in (4, 8):
            raise ValueError(f"segmenter.connectivity must be 4 or 8, got {connectivity}")
        noise = dict(noise or {})
        self.connectivity, self.grow_px, self.single_index = int(connectivity), int(grow_px), int(single_index)
        self.jitter_px = float(noise.pop("jitter_px", 0.0))
        self.merge, self.split = float(noise.pop("merge", 0.0)), float(noise.pop("split", 0.0))
        self.seed = int(noise.pop("seed", 0))
        if noise:
            raise ValueError(f"segmenter.noise: unknown keys {sorted(noise)}; expected jitter_px, merge, split, seed")
        if not (0 <= self.merge <= 1 and 0 <= self.split <= 1 and self.jitter_px >= 0):
            raise ValueError("segmenter.noise: merge and split are probabilities in [0, 1], jitter_px >= 0")
        self._classes: np.ndarray | None = None

    # -- the frame --------------------------------------------------------------------------
    def set_frame(self, frame) -> None:
        """Take the frame's image and its class image (a :class:`DataError` where it has none)."""
        if frame.pixel_classes is None:
            raise DataError(f"{frame.sequence}/{frame.frame_id}: segmenter=oracle needs the frame's per-pixel "
                            "class image (classes/ of the folder format, RELLIS-3D's label images); this "
                            "frame has none: use segmenter=opencv or segmenter=sam")
        if frame.pixel_classes.shape != frame.image.shape[:2]:
            raise DataError(f"{frame.sequence}/{frame.frame_id}: class image {frame.pixel_classes.shape} and "
                            f"image {frame.image.shape[:2]} differ in size")
        self._classes = np.asarray(frame.pixel_classes)
        self._image = None  # always re-encode: the class image may differ for the same pixels
        self.set_image(frame.image)

    def _rng(self, image: np.ndarray) -> np.random.Generator:
        digest = hashlib.sha1(image[::7, ::7].tobytes()).digest()[:8]
        return np.random.default_rng([self.seed, int.from_bytes(digest, "little")])

    def _encode(self, image: np.ndarray) -> None:
        if self._classes is None or self._classes.shape != image.shape[:2]:
            raise RuntimeError("segmenter=oracle reads the GT: call set_frame(frame), not set_image(image)")
        regions, region_class = class_regions(self._classes, self.connectivity)
        rng = self._rng(image)
        if self.split > 0:
            regions, region_class = self._split(regions, region_class, rng)
        if self.merge > 0:
            regions, region_class = self._merge(regions, region_class, rng)
        self.regions, self.region_class = regions, region_class
        H, W = image.shape[:2]
        if self.jitter_px > 0:  # a smooth field in [-jitter_px, jitter_px], a few bumps per image
            sigma = max(H, W) / 16.0
            field = ndimage.gaussian_filter(rng.standard_normal((H, W)), sigma)
            self.jitter = (self.jitter_px * field / max(np.abs(field).max(), 1e-9)).astype(np.float32)
        else:
            self.jitter = None

    def _split(self, regions, region_class, rng):
        """Cut each region in two along a random line through its centroid, with probability ``split``."""
        out, cls = regions.copy(), list(region_class)
        vv, uu = np.indices(regions.shape)
        for r in range(len(region_class)):
            if rng.random() >= self.split:
                continue
            inside = regions == r
            if inside.sum() < 2:
                continue
            a = rng.uniform(0, np.pi)
            side = (uu - uu[inside].mean()) * np.cos(a) + (vv - vv[inside].mean()) * np.sin(a) > 0
            cut = inside & side
            if cut.any() and (inside & ~side).any():
                out[cut] = len(cls)
                cls.append(int(region_class[r]))
        return out, np.asarray(cls, np.int64)

    def _merge(self, regions, region_class, rng):
        """Merge each region into a random neighbour with probability ``merge`` (the merged
        region keeps the neighbour's class, as a mask that leaks across a border would)."""
        n = len(region_class)
        adj = adjacency(regions, n)
        parent = np.arange(n)

        def root(i: int) -> int:
            while parent[i] != i:
                i = parent[i]
            return i

        for r in range(n):
            if adj[r] and rng.random() < self.merge:
                other = sorted(adj[r])[rng.integers(len(adj[r]))]
                a, b = root(r), root(other)
                if a != b:
                    parent[a] = b
        roots = np.array([root(i) for i in range(n)])
        _, new_id = np.unique(roots, return_inverse=True)
        return new_id[regions].astype(np.int32), region_class[np.unique(roots)]

    # -- prompts ----------------------------------------------------------------------------
    def _ids_at(self, uv: np.ndarray) -> np.ndarray:
        return pixel_lookup(self.regions, uv)

    def _grow(self, seeds: set[int], banned: set[int]) -> set[int]:
        """``seeds`` plus every region of a seed's class within ``grow_px`` of the mask, to closure."""
        classes = {int(self.region_class[s]) for s in seeds}
        out = set(seeds)
        size = 2 * self.grow_px + 1
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
        while True:
            near = cv2.dilate(np.isin(self.regions, list(out)).astype(np.uint8), kernel) > 0
            touched = {int(r) for r in np.unique(self.regions[near])}
            new = {r for r in touched - out - banned if int(self.region_class[r]) in classes}
            if not new:
                return out
            out |= new

    def _predict(self, pos: np.ndarray, neg: np.ndarray, multimask: bool) -> Candidates:
        banned = {int(r) for r in self._ids_at(neg)} if len(neg) else set()
        seeds = {int(r) for r in self._ids_at(pos)} - banned if len(pos) else set()
        if seeds:
            grown = self._grow(seeds, banned)
            hit = {int(self.region_class[s]) for s in seeds}
            every = {r for r in range(len(self.region_class)) if int(self.region_class[r]) in hit} - banned
            sets = [seeds, grown, every]
        else:  # only negatives, or every positive sits on a negative's region: nothing inside
            sets = [set(), set(), set()]
        masks, logits, scores = [], [], []
        for k, ids in enumerate(sets):
            m = np.isin(self.regions, list(ids)) if ids else np.zeros(self.regions.shape, bool)
            d = signed_distance(m) if m.any() else np.full(m.shape, -float(max(m.shape)), np.float32)
            if self.jitter is not None:
                d = d + self.jitter
            m = d > 0
            masks.append(m)
            logits.append(d)
            ins_p = float(pixel_lookup(m, pos).mean()) if len(pos) else 1.0
            ins_n = float(pixel_lookup(m, neg).mean()) if len(neg) else 0.0
            scores.append(ins_p * (1.0 - ins_n) - 0.02 * k)
        cand = Candidates(np.stack(masks), np.asarray(scores, np.float32), np.stack(logits).astype(np.float32))
        if multimask:
            return cand
        i = self.single_index
        return Candidates(cand.masks[i : i + 1], cand.scores[i : i + 1], cand.logits[i : i + 1])
