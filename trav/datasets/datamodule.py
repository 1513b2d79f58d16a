"""The training data: frames of a dataset split with their labels from the label store.

Each item (one frame, resized to the training size ``image_size`` = (W, H)) is the batch
contract of ``trav.models``:

* ``image``        (3, H, W) float32, normalised with the image encoder's ``mean``/``std``
* ``lidar``        (5, H, W) float32 x, y, z, r, d on the camera plane (EPMF-style, zero where
                   no point lands; LiDAR frame, metres)
* ``dense``        (H, W) uint8 dense label 1/0/255 from the store
* ``dense_masked`` (H, W) uint8 ``dense`` with pixels that conflict with the dilated sparse
                   LiDAR labels set to 255 (the refined-loss mask, paper Sec. III-B-2)
* ``sparse``       (H, W) uint8 sparse LiDAR labels rasterised, 255 where there is none
* ``gt``           (H, W) uint8 ground truth (all 255 where the split has none)
  (``dense``, ``sparse`` and ``gt`` are 255 on the robot's own body, ``Frame.ego_mask``)
* ``valid_gt``     () bool whether ``gt`` is real

Augmentations keep the two modalities aligned: a horizontal flip flips every map and negates
the LiDAR ``y`` channel (the mirrored scene's left is its right), a random resized crop
crops every map the same way (the LiDAR channels keep their metric values), and colour jitter
touches the RGB image only.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence as Seq

import cv2
import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader
from torch.utils.data import Dataset as TorchDataset

from trav.data import Frame, Sequence
from trav.datasets.inputs import frame_inputs, normalise_image
from trav.labelers.base import LabelResult
from trav.labelers.store import LabelStore
from trav.losses.refined import mask_conflicts

IGNORE = 255
log = logging.getLogger("trav.datamodule")


def rasterise_sparse(uv: np.ndarray, labels: np.ndarray, size_hw: tuple[int, int], scale: tuple[float, float]) -> np.ndarray:
    """(M, 2) pixel coords of the original image and (M,) 0/1 labels -> (H, W) uint8 map at the
    training size (255 where no label; a 0 wins over a 1 in the same pixel, conservatively)."""
    H, W = size_hw
    out = np.full((H, W), IGNORE, np.uint8)
    if len(uv) == 0:
        return out
    u = np.clip(np.floor(uv[:, 0] * scale[0]).astype(np.int64), 0, W - 1)
    v = np.clip(np.floor(uv[:, 1] * scale[1]).astype(np.int64), 0, H - 1)
    order = np.argsort(-labels.astype(np.int64), kind="stable")  # ones first, zeros overwrite
    out[v[order], u[order]] = labels[order]
    return out


def frame_item(frame: Frame, label: LabelResult | None, *, image_size: Seq[int], mean: np.ndarray,
               std: np.ndarray, sparse_dilation: int = 5, augment=None) -> dict[str, torch.Tensor]:
    """One frame and its label -> the batch contract's item (the module docstring's keys and
    shapes, at ``image_size`` = (W, H)). The one function the datamodule and the online learner
    (:mod:`trav.deploy.online`) build their training items with.

    Args:
        frame: the frame (image at the camera's resolution, raw scan, calib, optional GT / ego).
        label: its :class:`~trav.labelers.base.LabelResult` at the camera's resolution (``None``:
            all-255 labels, for GT-only evaluation).
        mean, std: (3, 1, 1) float32 RGB normalisation of the image encoder.
        sparse_dilation: radius (px at ``image_size``) of the refined-loss mask's dilation.
        augment: optional ``(image, lidar, maps) -> (image, lidar, maps)`` applied before the
            refined-loss mask (``LabelledFrames._augment``).
    """
    W0, H0 = frame.calib.image_size
    W, H = int(image_size[0]), int(image_size[1])
    sx, sy = W / W0, H / H0
    inputs = frame_inputs(frame.image, frame.points, frame.calib, (W, H))
    image, lidar = inputs.image, inputs.lidar
    if label is not None:
        dense = cv2.resize(label.dense, (W, H), interpolation=cv2.INTER_NEAREST)
        sparse = rasterise_sparse(label.sparse_uv, label.sparse_labels, (H, W), (sx, sy))
    else:
        dense = np.full((H, W), IGNORE, np.uint8)
        sparse = dense.copy()
    has_gt = frame.gt is not None
    gt = cv2.resize(frame.gt, (W, H), interpolation=cv2.INTER_NEAREST) if has_gt else np.full((H, W), IGNORE, np.uint8)
    maps = {"dense": dense, "sparse": sparse, "gt": gt}
    if frame.ego_mask is not None:  # the robot's body: ignored by the loss and the metrics
        ego = cv2.resize(frame.ego_mask.astype(np.uint8), (W, H), interpolation=cv2.INTER_NEAREST) > 0
        maps = {n: np.where(ego, np.uint8(IGNORE), m).astype(np.uint8) for n, m in maps.items()}
    if augment is not None:
        image, lidar, maps = augment(image, lidar, maps)
    maps["dense_masked"] = mask_conflicts(maps["dense"], maps["sparse"], radius=sparse_dilation)
    img = normalise_image(image, mean, std)
    out = {"image": torch.from_numpy(np.ascontiguousarray(img)), "lidar": torch.from_numpy(np.ascontiguousarray(lidar))}
    out.update({n: torch.from_numpy(np.ascontiguousarray(m)) for n, m in maps.items()})
    out["valid_gt"] = torch.tensor(has_gt)
    return out


class LabelledFrames(TorchDataset):
    """Frames ``(sequence, index)`` with labels in ``store`` (or none, for GT-only evaluation).

    Args:
        sequences: the split's sequences.
        store: the label store; ``None`` yields all-255 labels (test-time evaluation).
        image_size: (W, H) training/eval resolution.
        mean, std: RGB normalisation of the image encoder.
        sparse_dilation: radius (px at ``image_size``) of the refined-loss mask's dilation.
        augment: enable flip / crop / colour jitter (training only).
    """

    def __init__(self, sequences: Seq[Sequence], store: LabelStore | None, *, image_size: Seq[int],
                 mean: Seq[float], std: Seq[float], sparse_dilation: int = 5, augment: bool = False,
                 crop_scale: tuple[float, float] = (0.7, 1.0), jitter: float = 0.2, seed: int = 0):
        self.sequences = list(sequences)
        self.store = store
        self.size = (int(image_size[0]), int(image_size[1]))
        self.mean = np.asarray(mean, np.float32).reshape(3, 1, 1)
        self.std = np.asarray(std, np.float32).reshape(3, 1, 1)
        self.sparse_dilation, self.augment = int(sparse_dilation), bool(augment)
        self.crop_scale, self.jitter = crop_scale, float(jitter)
        self.rng = np.random.default_rng(seed)
        index = [(k, i) for k, s in enumerate(self.sequences) for i in range(len(s))]
        if store is not None:  # only whole labels made from today's input files
            files = set(store.labelled())
            with_file = [(k, i) for k, i in index if self.key(k, i) in files]
            index = [(k, i) for k, i in with_file
                     if store.status(self.key(k, i), self.sequences[k].fingerprint(i)) == "ok"]
            if len(index) < len(with_file):
                log.warning("%d of %d labels in %s are stale (their input files changed) or corrupt "
                            "and are left out; rerun stages=[label] to relabel them",
                            len(with_file) - len(index), len(with_file), store.root)
        self.index = index

    def key(self, k: int, i: int) -> str:
        return self.sequences[k].key(i)

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, j: int) -> dict[str, torch.Tensor]:
        k, i = self.index[j]
        frame = self.sequences[k][i]
        lab = self.store.load(self.key(k, i)) if self.store is not None else None
        return frame_item(frame, lab, image_size=self.size, mean=self.mean, std=self.std,
                          sparse_dilation=self.sparse_dilation,
                          augment=self._augment if self.augment else None)

    def _augment(self, image, lidar, maps):
        rng = self.rng
        H, W = image.shape[:2]
        if rng.random() < 0.5:  # horizontal flip: mirror every map, negate LiDAR y
            image, lidar = image[:, ::-1], lidar[:, :, ::-1].copy()
            lidar[1] *= -1
            maps = {n: m[:, ::-1] for n, m in maps.items()}
        s = rng.uniform(*self.crop_scale)
        if s < 0.999:  # random crop, resized back; nearest for labels and LiDAR
            ch, cw = int(H * s), int(W * s)
            y0, x0 = rng.integers(0, H - ch + 1), rng.integers(0, W - cw + 1)
            crop = (slice(y0, y0 + ch), slice(x0, x0 + cw))
            image = cv2.resize(np.ascontiguousarray(image[crop]), (W, H), interpolation=cv2.INTER_LINEAR)
            lidar = np.stack([cv2.resize(np.ascontiguousarray(c[crop]), (W, H), interpolation=cv2.INTER_NEAREST) for c in lidar])
            maps = {n: cv2.resize(np.ascontiguousarray(m[crop]), (W, H), interpolation=cv2.INTER_NEAREST) for n, m in maps.items()}
        if self.jitter > 0:  # brightness / contrast / saturation, RGB only
            img = image.astype(np.float32)
            b, c, sat = (1 + rng.uniform(-self.jitter, self.jitter, 3))
            grey = img.mean(axis=2, keepdims=True)
            img = (img - img.mean()) * c + img.mean() * b
            img = grey + (img - grey) * sat
            image = np.clip(img, 0, 255).astype(np.uint8)
        return np.ascontiguousarray(image), np.ascontiguousarray(lidar), {n: np.ascontiguousarray(m) for n, m in maps.items()}


def seed_worker(worker_id: int) -> None:
    """DataLoader ``worker_init_fn``: give the worker's copy of the dataset its own augmentation
    stream. Each worker is forked with the parent's ``rng`` state, so without this every worker
    would flip and crop its frames exactly like the others. ``torch``'s per-worker seed (the
    loader generator's base seed + worker id) keeps a seeded run reproducible; the DDP rank is
    mixed in so that ranks do not repeat each other either."""
    info = torch.utils.data.get_worker_info()
    if info is not None and hasattr(info.dataset, "rng"):
        info.dataset.rng = np.random.default_rng([info.seed, _rank()])


def _rank() -> int:
    dist = torch.distributed
    return dist.get_rank() if dist.is_available() and dist.is_initialized() else 0


def make_loader(ds: LabelledFrames, *, batch_size: int, shuffle: bool, num_workers: int = 0, seed: int = 0) -> DataLoader:
    """The DataLoader of ``ds``. With ``num_workers=0`` under DDP, every rank would draw the
    same augmentations from ``ds.rng`` (one seed for all ranks): ranks above 0 get a stream of
    their own (``[seed, rank]``); rank 0 and a single process keep ``default_rng(seed)``, so a
    one-process run is unchanged. With workers, :func:`seed_worker` does the same per worker."""
    rank = _rank()
    if num_workers == 0 and rank > 0 and hasattr(ds, "rng"):
        ds.rng = np.random.default_rng([seed, rank])
    g = torch.Generator()
    g.manual_seed(seed)
    return DataLoader(ds, batch_size=batch_size, shuffle=shuffle, num_workers=num_workers,
                      generator=g, drop_last=False, persistent_workers=num_workers > 0,
                      worker_init_fn=seed_worker)


class TravDataModule(pl.LightningDataModule):
    """The LightningDataModule of a run: the train split with its label store (training) and
    the test split with GT (evaluation).

    Args:
        train_sequences, test_sequences: the two splits' sequences (either may be empty).
        store: the label store holding the training labels (``None``: evaluation only).
        frames_kwargs: :class:`LabelledFrames` keyword arguments shared by both splits
            (``image_size``, ``mean``, ``std``, ``sparse_dilation``, ``seed``).
        augment: augment the training frames.
        batch_size, num_workers, seed: DataLoader settings.
    """

    def __init__(self, train_sequences: Seq[Sequence], test_sequences: Seq[Sequence],
                 store: LabelStore | None, *, frames_kwargs: dict, augment: bool = True,
                 batch_size: int = 4, num_workers: int = 0, seed: int = 0):
        super().__init__()
        self.train_set = LabelledFrames(train_sequences, store, augment=augment, **frames_kwargs) if store else None
        self.test_set = LabelledFrames(test_sequences, None, augment=False, **frames_kwargs)
        self.batch_size, self.num_workers, self.seed = int(batch_size), int(num_workers), int(seed)

    def train_dataloader(self) -> DataLoader:
        return make_loader(self.train_set, batch_size=self.batch_size, shuffle=True,
                           num_workers=self.num_workers, seed=self.seed)

    def test_dataloader(self) -> DataLoader:
        return make_loader(self.test_set, batch_size=self.batch_size, shuffle=False,
                           num_workers=self.num_workers, seed=self.seed)
