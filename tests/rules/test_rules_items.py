"""A training item's label maps against values worked out by hand: sparse points rasterised at
the training size (one point, points on the image border, different x and y scales), labels
resized by nearest neighbour (never blended), and frames without ground truth."""

from __future__ import annotations

import numpy as np
import torch

from tests.conftest import forward_calib_dict, ground_scan
from trav.data import Calib, Frame, Sequence
from trav.datasets.datamodule import LabelledFrames, rasterise_sparse
from trav.labelers.base import LabelResult
from trav.labelers.store import LabelStore


def test_a_single_sparse_point_is_rasterised():
    out = rasterise_sparse(np.array([[10.0, 6.0]]), np.array([1], np.uint8), (12, 16), (0.5, 0.5))
    expected = np.full((12, 16), 255, np.uint8)
    expected[3, 5] = 1
    np.testing.assert_array_equal(out, expected)
    empty = rasterise_sparse(np.zeros((0, 2)), np.zeros(0, np.uint8), (12, 16), (0.5, 0.5))
    assert empty.dtype == np.uint8 and (empty == 255).all()


def test_sparse_points_use_the_x_scale_for_u_and_the_y_scale_for_v():
    # original 40 x 30 image -> 20 x 5 training size: sx = 0.5, sy = 1/6
    out = rasterise_sparse(np.array([[30.0, 18.0]]), np.array([0], np.uint8), (5, 20), (0.5, 1 / 6))
    assert out[3, 15] == 0 and (out == 255).sum() == 5 * 20 - 1


def test_sparse_points_past_the_border_are_clipped_into_the_image():
    """Points that round into the image may sit half a pixel outside it (u = -0.4); a caller's
    point past the last pixel is clipped too, never wrapped or dropped."""
    uv = np.array([[-0.4, 5.0], [5.0, -0.4], [99.0, 4.0], [4.0, 99.0]])
    out = rasterise_sparse(uv, np.array([1, 0, 1, 0], np.uint8), (8, 10), (1.0, 1.0))
    assert out[5, 0] == 1 and out[0, 5] == 0 and out[4, 9] == 1 and out[7, 4] == 0
    assert (out != 255).sum() == 4


# -- items of a tiny in-memory drive ---------------------------------------------------------

W0, H0 = 64, 48
SIZE = (32, 24)  # half


def _label() -> np.ndarray:
    """Odd-width stripes: a blending (bilinear) resize would make 128s and 0.5s out of them."""
    d = np.zeros((H0, W0), np.uint8)
    d[:, 1::2] = 1
    d[:5] = 255
    return d


def _drive(with_gt: bool) -> Sequence:
    c = forward_calib_dict(W0, H0)
    calib = Calib(np.array(c["K"]), np.array(c["T_cam_lidar"]), (W0, H0))
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (H0, W0, 3), np.uint8)
    points = ground_scan(rng)
    gt = _label()[::-1].copy() if with_gt else None

    def load(i: int) -> Frame:
        return Frame(image, points, calib, None, 0.1 * i, "s", i, f"{i:04d}", gt=gt)

    return Sequence("s", calib, ["0000", "0001"], np.arange(2) * 0.1, None, loader=load)


def test_labels_and_gt_are_resized_by_nearest_neighbour(tmp_path):
    seq = _drive(with_gt=True)
    store = LabelStore(tmp_path / "labels")
    store.save(seq.key(0), LabelResult(_label(), np.zeros((0, 2), np.float32), np.zeros(0, np.uint8), {}),
               seq.fingerprint(0))
    item = LabelledFrames([seq], store, image_size=SIZE, mean=(0.5,) * 3, std=(0.5,) * 3)[0]
    # cv2's nearest neighbour at exactly half size takes source pixel (2y, 2x)
    np.testing.assert_array_equal(item["dense"].numpy(), _label()[::2, ::2])
    np.testing.assert_array_equal(item["gt"].numpy(), _label()[::-1][::2, ::2])
    for k in ("dense", "sparse", "gt", "dense_masked"):
        assert item[k].dtype == torch.uint8, k
    assert bool(item["valid_gt"])


def test_a_frame_without_gt_is_all_ignore_and_marked_invalid():
    seq = _drive(with_gt=False)
    item = LabelledFrames([seq], None, image_size=SIZE, mean=(0.5,) * 3, std=(0.5,) * 3)[1]
    for k in ("dense", "sparse", "gt", "dense_masked"):
        assert item[k].dtype == torch.uint8 and item[k].shape == (SIZE[1], SIZE[0]), k
        assert (item[k] == 255).all(), k
    assert not bool(item["valid_gt"])


def test_the_ego_mask_is_resized_by_nearest_neighbour_and_ignores_every_map(tmp_path):
    import cv2

    seq = _drive(with_gt=True)
    ego = np.zeros((H0, W0), bool)
    ego[11:, 20:44] = True  # the robot's hood: from an odd row, so a blending resize widens it
    base = seq.loader

    def load(i: int) -> Frame:
        f = base(i)
        f.ego_mask = ego
        return f

    seq.loader = load
    store = LabelStore(tmp_path / "labels")
    store.save(seq.key(0), LabelResult(_label(), np.array([[30.0, 40.0]], np.float32), np.array([1], np.uint8), {}),
               seq.fingerprint(0))
    item = LabelledFrames([seq], store, image_size=SIZE, mean=(0.5,) * 3, std=(0.5,) * 3)[0]
    small = ego[::2, ::2]  # nearest at half size: source pixel (2y, 2x): rows 6.., columns 10..21
    blended = cv2.resize(ego.astype(np.uint8), SIZE, interpolation=cv2.INTER_LINEAR) > 0
    assert not np.array_equal(small, blended)  # the data tells the two resizes apart
    for k in ("dense", "sparse", "gt", "dense_masked"):
        m = item[k].numpy()
        assert item[k].dtype == torch.uint8, k
        assert (m[small] == 255).all(), k
    np.testing.assert_array_equal(item["dense"].numpy()[~small], _label()[::2, ::2][~small])
    np.testing.assert_array_equal(item["gt"].numpy()[~small], _label()[::-1][::2, ::2][~small])


def test_the_image_is_normalised_with_float32_mean_and_std():
    """``(x / 255 - mean) / std`` with mean and std held as float32 (as the image encoder's
    normalisation is): bit for bit, on a mean and std that float32 cannot hold exactly."""
    import cv2

    from trav.datasets.inputs import normalise_image

    mean, std = (0.485, 0.456, 0.406), (0.229, 0.224, 0.225)
    seq = _drive(with_gt=True)
    item = LabelledFrames([seq], None, image_size=SIZE, mean=mean, std=std)[0]
    small = cv2.resize(seq[0].image, SIZE, interpolation=cv2.INTER_AREA)
    f32 = normalise_image(small, np.float32(mean).reshape(3, 1, 1), np.float32(std).reshape(3, 1, 1))
    f64 = normalise_image(small, np.float64(mean).reshape(3, 1, 1), np.float64(std).reshape(3, 1, 1))
    assert item["image"].dtype == torch.float32
    np.testing.assert_array_equal(item["image"].numpy(), f32)
    assert not np.array_equal(f32, f64)  # the data tells the two apart


def test_the_augmentation_stream_comes_from_the_seed(tmp_path):
    seq = _drive(with_gt=True)

    def images(seed: int) -> list[torch.Tensor]:
        fr = LabelledFrames([seq], None, image_size=SIZE, mean=(0.5,) * 3, std=(0.5,) * 3, augment=True,
                            seed=seed)
        return [fr[i % 2]["image"] for i in range(6)]

    a, b, c = images(4), images(4), images(5)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(torch.equal(x, y) for x, y in zip(a, c, strict=True))


def test_make_loader_defaults_to_no_worker_processes():
    from trav.datasets.datamodule import make_loader

    loader = make_loader(list(range(6)), batch_size=2, shuffle=False)
    assert loader.num_workers == 0 and not loader.persistent_workers and loader.drop_last is False


def test_stale_labels_are_left_out_with_one_warning_that_counts_them(folder_drive, tmp_path, caplog):
    import logging

    from trav.datasets.folder import FolderDataset

    (seq,) = FolderDataset(root=str(folder_drive)).sequences("train")
    store = LabelStore(tmp_path / "labels")
    lab = LabelResult(np.zeros((48, 64), np.uint8), np.zeros((0, 2), np.float32), np.zeros(0, np.uint8), {})
    store.save(seq.key(0), lab, seq.fingerprint(0))

    def stale_warnings() -> list[str]:
        return [r.getMessage() for r in caplog.records if "stale" in r.getMessage()]

    with caplog.at_level(logging.WARNING):
        fr = LabelledFrames([seq], store, image_size=SIZE, mean=(0.5,) * 3, std=(0.5,) * 3)
    assert len(fr) == 1 and stale_warnings() == []
    store.save(seq.key(1), lab, "a fingerprint of other input files")
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        fr = LabelledFrames([seq], store, image_size=SIZE, mean=(0.5,) * 3, std=(0.5,) * 3)
    assert len(fr) == 1
    assert stale_warnings() == [f"1 of 2 labels in {store.root} are stale (their input files changed) or corrupt "
                                "and are left out; rerun stages=[label] to relabel them"]
