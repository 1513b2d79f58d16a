"""The predictor's per-camera state (``Predictor._buffers``, ``trav/deploy/predictor.py``):
the aspect-ratio warning word for word, once per camera size and only beyond 1%, the scaled
calibration reused for the same camera and remade for another, on a tiny dual-stream network
with random weights (what it predicts does not matter here, only which camera it projects with).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.test_module import tiny_cfg
from trav.data import Calib
from trav.deploy.checkpoint import build_network
from trav.deploy.predictor import Predictor

NET = (96, 64)  # (W, H), aspect 1.5


@pytest.fixture(scope="module")
def model():
    return build_network(tiny_cfg("dual_stream"))


def cam(W: int, H: int, f: float = 100.0) -> Calib:
    K = np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1.0]])
    return Calib(K=K, T_cam_lidar=np.eye(4), image_size=(W, H))


def frame(calib: Calib, seed: int = 0):
    W, H = calib.image_size
    rng = np.random.default_rng(seed)
    image = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    pts = np.stack([rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200), rng.uniform(2, 8, 200),
                    rng.uniform(0, 1, 200)], 1).astype(np.float32)  # camera = LiDAR frame, z ahead
    return image, pts, calib


def warnings_of(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "trav.deploy" and r.levelname == "WARNING"]


def test_the_squash_warning_word_for_word(model, caplog):
    p = Predictor(model, NET, device="cpu")
    with caplog.at_level("WARNING", logger="trav.deploy"):
        p(*frame(cam(128, 96)))  # 4:3 into 3:2: 0.889, squashed vertically
        p(*frame(cam(192, 96)))  # 2:1 into 3:2: 1.333, squashed horizontally
    assert warnings_of(caplog) == [
        "camera 128x96 (aspect 1.333) is resized to the network's 96x64 (aspect 1.500): the image "
        "is squashed 11% vertically; train at this camera's aspect ratio (train.image_size) for "
        "the best result",
        "camera 192x96 (aspect 2.000) is resized to the network's 96x64 (aspect 1.500): the image "
        "is squashed 33% horizontally; train at this camera's aspect ratio (train.image_size) for "
        "the best result",
    ]


def test_the_warning_is_once_per_camera_size_and_only_beyond_one_percent(model, caplog):
    p = Predictor(model, NET, device="cpu")
    with caplog.at_level("WARNING", logger="trav.deploy"):
        p(*frame(cam(144, 96)))          # the network's aspect: nothing to say
        p(*frame(cam(145, 96)))          # 0.69% off: within 1%
        assert warnings_of(caplog) == []
        p(*frame(cam(146, 96)))          # 1.39% off
        p(*frame(cam(146, 96)))          # the same size, another Calib object: said already
        p(*frame(cam(146, 96, f=90.0)))
        assert len(warnings_of(caplog)) == 1
        assert "camera 146x96 (aspect 1.521)" in warnings_of(caplog)[0]
        assert "squashed 1% horizontally" in warnings_of(caplog)[0]
        p(*frame(cam(128, 96)))          # another size: said once more
        p(*frame(cam(146, 96)))
    assert len(warnings_of(caplog)) == 2


def test_the_scaled_calib_is_kept_for_its_camera_and_remade_for_another(model):
    p = Predictor(model, NET, device="cpu")
    a, b = cam(128, 96, f=100.0), cam(128, 96, f=60.0)
    scaled_a = p._buffers(a)[0]
    assert p._buffers(a)[0] is scaled_a  # the same camera: nothing rebuilt
    np.testing.assert_allclose(scaled_a.K, a.scaled(96 / 128, 64 / 96).K)
    scaled_b = p._buffers(b)[0]
    np.testing.assert_allclose(scaled_b.K, b.scaled(96 / 128, 64 / 96).K)
    # a prediction after a camera change projects with the new camera, as a fresh predictor does
    p(*frame(a))
    got = p(*frame(b, seed=1))
    want = Predictor(model, NET, device="cpu")(*frame(b, seed=1))
    np.testing.assert_array_equal(np.isnan(got.point_prob), np.isnan(want.point_prob))
    np.testing.assert_allclose(got.prob, want.prob, atol=1e-6)
    assert got.points_in_view == want.points_in_view


def test_the_staging_buffers_are_filled_in_place(model):
    """The resized image goes into the predictor's own (H, W, 3) uint8 array, every frame, and
    the device tensors live on the predictor's device (``meta`` here: any device but the
    default's cpu)."""
    p = Predictor(model, NET, device="cpu")
    image, pts, calib = frame(cam(128, 96))
    p(image, pts, calib)
    small = p._buf["small"]
    assert small.dtype == np.uint8 and small.shape == (64, 96, 3)
    np.testing.assert_array_equal(small, cv2.resize(image, NET, interpolation=cv2.INTER_AREA))
    image2 = frame(cam(128, 96), seed=5)[0]
    p(image2, pts, calib)
    assert p._buf["small"] is small  # the same array, refilled
    np.testing.assert_array_equal(small, cv2.resize(image2, NET, interpolation=cv2.INTER_AREA))
    # a network of its own: Module.to() moves in place, and the module-scoped `model` on the
    # meta device (no data) fails every later test that runs it (mutmut runs them by duration)
    m = Predictor(build_network(tiny_cfg("dual_stream")), NET, device="meta")
    _, buf = m._buffers(cam(128, 96))
    assert buf["image"].device.type == "meta" and buf["lidar"].device.type == "meta"
    assert buf["image"].shape == (1, 3, 64, 96) and buf["lidar"].shape == (1, 5, 64, 96)
