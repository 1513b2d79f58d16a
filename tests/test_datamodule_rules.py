"""The datamodule's items against values built by hand from the store's labels: the resize of
each map, the rasterised sparse label at the training size, the refined-loss mask, the image
normalisation, and augmentations that keep every map aligned (flip negates LiDAR y)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from trav.datasets.datamodule import LabelledFrames, TravDataModule
from trav.datasets.folder import FolderDataset
from trav.geometry.camera_plane import lidar_camera_plane
from trav.labelers.base import LabelResult
from trav.labelers.store import LabelStore
from trav.losses.refined import mask_conflicts

W0, H0 = 64, 48       # the folder drive's images
SIZE = (32, 24)       # training size (W, H): half
MEAN, STD = (0.5, 0.4, 0.3), (0.2, 0.25, 0.5)


def _dense() -> np.ndarray:
    d = np.zeros((H0, W0), np.uint8)
    d[24:] = 1
    d[:4] = 255
    return d


# sparse points in original pixels and where they land at half size (floor(uv * 0.5))
SPARSE_UV = np.array([[10.0, 30.0], [11.9, 31.9], [40.0, 10.0], [63.9, 47.9]], np.float32)
SPARSE_LAB = np.array([1, 0, 1, 1], np.uint8)   # the first two share the pixel (u 5, v 15): 0 wins
SPARSE_AT = {(15, 5): 0, (5, 20): 1, (23, 31): 1}


@pytest.fixture
def store_and_seqs(folder_drive: Path, tmp_path: Path):
    ds = FolderDataset(root=str(folder_drive))
    seqs = ds.sequences("train")
    store = LabelStore(tmp_path / "labels")
    for i in (0, 2):  # frames 1, 3, 4 stay unlabelled
        # with the frame's input fingerprint, as the label stage saves it (a label without one is stale)
        store.save(seqs[0].key(i), LabelResult(_dense(), SPARSE_UV, SPARSE_LAB, {}), seqs[0].fingerprint(i))
    return store, seqs


def frames(store, seqs, **kw) -> LabelledFrames:
    return LabelledFrames(seqs, store, image_size=SIZE, mean=MEAN, std=STD, **kw)


def test_item_by_hand(store_and_seqs):
    store, seqs = store_and_seqs
    ds = frames(store, seqs, sparse_dilation=2)
    assert len(ds) == 2  # only the labelled frames
    item = ds[1]
    frame = seqs[0][2]   # the second labelled frame
    W, H = SIZE
    assert item["image"].shape == (3, H, W) and item["image"].dtype == torch.float32
    img = cv2.resize(frame.image, SIZE, interpolation=cv2.INTER_AREA).astype(np.float32) / 255
    for c in range(3):
        np.testing.assert_allclose(item["image"][c].numpy(), (img[..., c] - MEAN[c]) / STD[c], atol=1e-5)
    # dense: nearest resize of the store's label (rows 0-1 ignored, 12+ traversable at half size)
    dense = item["dense"].numpy()
    assert (dense[:2] == 255).all() and (dense[2:12] == 0).all() and (dense[12:] == 1).all()
    sparse = item["sparse"].numpy()
    assert {(int(v), int(u)): int(sparse[v, u]) for v, u in zip(*np.nonzero(sparse != 255), strict=True)} == SPARSE_AT
    np.testing.assert_array_equal(item["dense_masked"].numpy(), mask_conflicts(dense, sparse, radius=2))
    # the 0 at (15, 5) lies in the dense 1 region: its disc of radius 2 is masked out
    assert item["dense_masked"][15, 5] == 255 and item["dense_masked"][15, 9] == 1
    lidar = lidar_camera_plane(frame.points, frame.calib.scaled(W / W0, H / H0), occlusion=True)
    np.testing.assert_allclose(item["lidar"].numpy(), lidar, atol=1e-6)
    assert item["lidar"].shape == (5, H, W) and (item["lidar"][4] > 0).any()
    gt = cv2.resize(frame.gt, SIZE, interpolation=cv2.INTER_NEAREST)
    np.testing.assert_array_equal(item["gt"].numpy(), gt)
    assert bool(item["valid_gt"])


def test_evaluation_frames_without_a_store(store_and_seqs):
    _, seqs = store_and_seqs
    ds = frames(None, seqs)
    assert len(ds) == 5  # every frame
    item = ds[3]
    assert (item["dense"] == 255).all() and (item["sparse"] == 255).all()
    assert (item["dense_masked"] == 255).all() and bool(item["valid_gt"])


def test_flip_mirrors_every_map_and_negates_lidar_y(store_and_seqs):
    store, seqs = store_and_seqs
    plain = frames(store, seqs)[0]
    aug = frames(store, seqs, augment=True, crop_scale=(1.0, 1.0), jitter=0.0, seed=3)
    seen = set()
    for _ in range(12):
        item = aug[0]
        flipped = not torch.equal(item["lidar"], plain["lidar"])  # the drive's images are symmetric
        seen.add(flipped)
        ref = {k: v.flip(-1) if flipped else v for k, v in plain.items() if k != "valid_gt"}
        if flipped:
            ref["lidar"] = ref["lidar"].clone()
            ref["lidar"][1] *= -1
        for k, v in ref.items():
            assert torch.allclose(item[k].float(), v.float(), atol=1e-6), k
    assert seen == {True, False}  # both happened


def test_crop_keeps_labels_and_lidar_aligned(store_and_seqs):
    """The store's dense label here is the GT's traversable region; after any crop the two
    still agree pixel for pixel, and LiDAR pixels keep their metric values."""
    store, seqs = store_and_seqs
    frame = seqs[0][0]
    store.save(seqs[0].key(0), LabelResult(frame.gt.copy(), SPARSE_UV, SPARSE_LAB, {}), seqs[0].fingerprint(0))
    plain = frames(store, seqs)[0]
    aug = frames(store, seqs, augment=True, crop_scale=(0.5, 0.6), jitter=0.3, seed=1)
    values = set(np.unique(plain["lidar"][2].numpy()).round(4))
    for _ in range(4):
        item = aug[0]
        np.testing.assert_array_equal(item["dense"].numpy(), item["gt"].numpy())
        np.testing.assert_array_equal(item["dense_masked"].numpy(),
                                      mask_conflicts(item["dense"].numpy(), item["sparse"].numpy(), radius=5))
        z = np.abs(item["lidar"][2].numpy()).round(4)  # |z|: a flip changes y only
        assert set(np.unique(z)) <= {abs(v) for v in values}
        assert set(np.unique(item["sparse"].numpy())) <= {0, 1, 255}
        assert not torch.equal(item["image"], plain["image"])


def test_datamodule_loaders(store_and_seqs, folder_drive: Path):
    store, seqs = store_and_seqs
    test_seqs = FolderDataset(root=str(folder_drive)).sequences("test")
    dm = TravDataModule(seqs, test_seqs, store, frames_kwargs={"image_size": SIZE, "mean": MEAN, "std": STD},
                        augment=False, batch_size=2)
    (batch,) = list(dm.train_dataloader())
    assert batch["image"].shape == (2, 3, SIZE[1], SIZE[0]) and batch["sparse"].dtype == torch.uint8
    batches = list(dm.test_dataloader())
    assert [len(b["gt"]) for b in batches] == [2, 2, 1]  # 5 test frames, not dropped
    assert (batches[0]["dense"] == 255).all()
    assert TravDataModule(seqs, test_seqs, None, frames_kwargs={"image_size": SIZE, "mean": MEAN,
                                                                "std": STD}).train_set is None


def test_training_loader_shuffles_reproducibly_and_evaluation_does_not(store_and_seqs, folder_drive: Path):
    from torch.utils.data import RandomSampler, SequentialSampler

    from trav.datasets.datamodule import make_loader

    store, seqs = store_and_seqs
    test_seqs = FolderDataset(root=str(folder_drive)).sequences("test")
    kw = {"image_size": SIZE, "mean": MEAN, "std": STD}
    dm = TravDataModule(seqs, test_seqs, store, frames_kwargs=kw)
    # defaults: training frames augmented, evaluation frames never; batches of 4, no workers
    assert dm.train_set.augment is True and dm.test_set.augment is False
    assert TravDataModule(seqs, test_seqs, store, frames_kwargs=kw, augment=False).train_set.augment is False
    train, test = dm.train_dataloader(), dm.test_dataloader()
    assert isinstance(train.sampler, RandomSampler) and isinstance(test.sampler, SequentialSampler)
    assert (train.batch_size, test.batch_size, train.num_workers, test.num_workers) == (4, 4, 0, 0)
    assert train.drop_last is False and test.drop_last is False
    # the shuffle order comes from the seed: the same seed, the same order; another, another
    ds = list(range(40))
    order = lambda seed: [int(i) for b in make_loader(ds, batch_size=8, shuffle=True, seed=seed) for i in b]  # noqa: E731
    assert order(0) == order(0) and order(0) != order(1) and sorted(order(0)) == ds
    default = [int(i) for b in make_loader(ds, batch_size=8, shuffle=True) for i in b]
    assert default == order(0)
    assert [int(i) for b in make_loader(ds, batch_size=8, shuffle=False) for i in b] == ds


def test_datamodule_passes_workers_and_seed_to_both_loaders(store_and_seqs, folder_drive: Path):
    from trav.datasets.datamodule import make_loader

    store, seqs = store_and_seqs
    test_seqs = FolderDataset(root=str(folder_drive)).sequences("test")
    dm = TravDataModule(seqs, test_seqs, store, frames_kwargs={"image_size": SIZE, "mean": MEAN, "std": STD},
                        augment=False, batch_size=1, num_workers=1, seed=7)
    train, test = dm.train_dataloader(), dm.test_dataloader()
    assert (train.num_workers, test.num_workers) == (1, 1) and train.persistent_workers
    # the loaders' generators are seeded with the module's seed (not the default 0)
    for loader in (train, test):
        assert torch.equal(loader.generator.get_state(), make_loader([0], batch_size=1, shuffle=False,
                                                                     seed=7).generator.get_state())
        assert not torch.equal(loader.generator.get_state(), make_loader([0], batch_size=1, shuffle=False,
                                                                         seed=0).generator.get_state())


class _Info:
    def __init__(self, dataset, seed):
        self.dataset, self.seed = dataset, seed


def test_seed_worker_reseeds_the_workers_copy_from_its_torch_seed(monkeypatch):
    """What a DataLoader worker runs at start (called here in-process, with the worker info
    torch would give): the dataset's rng becomes default_rng([worker seed, rank 0])."""
    from types import SimpleNamespace

    from trav.datasets import datamodule

    ds = SimpleNamespace(rng=np.random.default_rng(0))
    monkeypatch.setattr(torch.utils.data, "get_worker_info", lambda: _Info(ds, 1234))
    datamodule.seed_worker(0)
    assert ds.rng.random() == np.random.default_rng([1234, 0]).random()
    assert np.random.default_rng([1234, 0]).random() != np.random.default_rng([1234, 1]).random()
    # a dataset without an rng is left alone; outside a worker nothing happens
    plain = SimpleNamespace()
    monkeypatch.setattr(torch.utils.data, "get_worker_info", lambda: _Info(plain, 1))
    datamodule.seed_worker(0)
    assert not hasattr(plain, "rng")
    monkeypatch.setattr(torch.utils.data, "get_worker_info", lambda: None)
    datamodule.seed_worker(0)


def test_seed_worker_mixes_in_the_ddp_rank(monkeypatch):
    from types import SimpleNamespace

    from trav.datasets import datamodule

    ds = SimpleNamespace(rng=None)
    monkeypatch.setattr(torch.utils.data, "get_worker_info", lambda: _Info(ds, 99))
    monkeypatch.setattr(torch.distributed, "is_available", lambda: True)
    monkeypatch.setattr(torch.distributed, "is_initialized", lambda: True)
    monkeypatch.setattr(torch.distributed, "get_rank", lambda: 3)
    datamodule.seed_worker(0)
    assert ds.rng.random() == np.random.default_rng([99, 3]).random()
    monkeypatch.setattr(torch.distributed, "is_initialized", lambda: False)
    datamodule.seed_worker(0)
    assert ds.rng.random() == np.random.default_rng([99, 0]).random()
