"""Labeling at camera resolution (issue 11 A-5): the feature backbone and the segmenter run at
their own working resolution, the labels stay at the camera's, and small images are untouched."""

from dataclasses import replace

import cv2
import numpy as np
import pytest

from tests import labeler_scene as scene
from tests.test_labelers import build
from trav.labelers.common import DILATE_KERNEL_MAX_RADIUS, disk_dilate
from trav.vision.features import _target_size


def test_working_resolution_only_shrinks():
    # the default synthetic world (320 x 192) keeps its size: Table I's labels do not change
    assert _target_size(192, 320, 640, 32, upscale=False) == _target_size(192, 320, None, 32)
    h, w = _target_size(1200, 1920, 640, 32, upscale=False)
    assert w == 640 and h in (384, 416)  # 400 rounded to a multiple of 32
    assert _target_size(192, 320, 640, 32, upscale=True) == (384, 640)  # dinov2's behaviour


def test_large_dilation_matches_the_disc_kernel():
    m = np.zeros((300, 400), bool)
    m[200:260, 150:260] = True
    m[40, 50] = True
    r = DILATE_KERNEL_MAX_RADIUS + 28
    fast = disk_dilate(m, r)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    ref = cv2.dilate(m.astype(np.uint8), k).astype(bool)
    diff = fast != ref
    assert diff.sum() < 0.01 * ref.sum()  # only rim pixels differ
    dist = cv2.distanceTransform((~m).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    assert np.all(np.abs(dist[diff] - r) <= 1.5)
    assert fast[m].all() and not disk_dilate(np.zeros((5, 5), bool), r).any()


def _upsampled(frame, s: int):
    W, H = frame.calib.image_size
    big = (W * s, H * s)
    return replace(frame, image=cv2.resize(frame.image, big, interpolation=cv2.INTER_NEAREST),
                   calib=frame.calib.scaled(s), gt=cv2.resize(frame.gt, big, interpolation=cv2.INTER_NEAREST))


def test_ours_labels_a_large_frame_at_camera_resolution():
    """The toy scene at 192 x 128 and upsampled 3x to 576 x 384 (a larger camera): with the
    shipped backends at their working resolutions the label comes out at 576 x 384, the
    backbone sees at most its working size, and the label matches the small frame's."""
    from trav.vision.features import EffNetLite0Features
    from trav.vision.weightfree import OpenCVSegmenter

    seq, _ = scene.sequence()
    small = seq[0]
    big = _upsampled(small, 3)
    feats = EffNetLite0Features(resize_long=256, device="cpu")
    seen = []
    hook = feats.model.conv_stem.register_forward_hook(lambda m, i, o: seen.append(tuple(i[0].shape[-2:])))
    labeler = build("ours", (), segmenter=OpenCVSegmenter(), features=feats)
    try:
        res_big = labeler.label(seq, big)
        res_small = labeler.label(seq, small)
    finally:
        hook.remove()
    assert res_big.dense.shape == (384, 576) and res_small.dense.shape == (128, 192)
    assert max(seen[0]) <= 256 and seen[1] == (128, 192)  # shrunk to work; small kept as is
    down = cv2.resize(res_big.dense, (192, 128), interpolation=cv2.INTER_NEAREST)
    a, b = down == 1, res_small.dense == 1
    assert (a & b).sum() / max((a | b).sum(), 1) > 0.8
    gt = small.gt
    ok = gt != 255
    assert ((down == gt) & ok).sum() / ok.sum() == pytest.approx(((res_small.dense == gt) & ok).sum() / ok.sum(), abs=0.1)
