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
