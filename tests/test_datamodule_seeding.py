"""Each DataLoader worker augments with its own random stream (issue 11, item 11)."""

from __future__ import annotations

import numpy as np
import torch

from tests.conftest import forward_calib_dict, ground_scan
from trav.data import Calib, Frame, Sequence
from trav.datasets.datamodule import LabelledFrames, make_loader


def _frames() -> LabelledFrames:
    c = forward_calib_dict(64, 48)
    calib = Calib(np.array(c["K"]), np.array(c["T_cam_lidar"]), (64, 48))
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (48, 64, 3), np.uint8)
    points = ground_scan(rng)

    def load(i: int) -> Frame:  # every item is the same frame: only augmentation differs
        return Frame(image, points, calib, None, 0.1 * i, "s", i, f"{i:04d}")

    seq = Sequence("s", calib, [f"{i:04d}" for i in range(8)], np.arange(8) * 0.1, None, loader=load)
    return LabelledFrames([seq], None, image_size=(32, 24), mean=(0.5,) * 3, std=(0.25,) * 3,
                          augment=True, seed=0)


def _images(num_workers: int, seed: int = 0) -> torch.Tensor:
    loader = make_loader(_frames(), batch_size=1, shuffle=False, num_workers=num_workers, seed=seed)
    return torch.cat([b["image"] for b in loader])


def test_workers_do_not_repeat_each_others_augmentation():
    imgs = _images(num_workers=2)  # worker 0 takes items 0, 2, ...; worker 1 takes 1, 3, ...
    pairs = [(0, 1), (2, 3), (4, 5), (6, 7)]
    assert sum(torch.equal(imgs[a], imgs[b]) for a, b in pairs) == 0
    assert torch.equal(imgs, _images(num_workers=2))  # and the run stays reproducible
