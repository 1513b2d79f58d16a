"""What the predictor refuses, word for word, and what it runs the network under
(``Predictor.check`` and ``Predictor.forward``, ``trav/deploy/predictor.py``): an image that is
not (H, W, 3) uint8, an image of another size than its calib, a scan that is not (N, 3+);
the autocast dtype each precision names, and the network ``forward`` is handed (the online
learner's hand-over passes the one it read for the frame) over the predictor's own."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.rules.test_rules_predictor_buffers import NET, cam, frame
from tests.test_module import tiny_cfg
from trav.deploy.checkpoint import build_network
from trav.deploy.predictor import Predictor


@pytest.fixture(scope="module")
def predictor():
    return Predictor(build_network(tiny_cfg("dual_stream")), NET, device="cpu")


@pytest.mark.parametrize("image, got", [
    (np.zeros((96, 128, 3), np.float32), "(96, 128, 3) float32"),
    (np.zeros((96, 128), np.uint8), "(96, 128) uint8"),
    (np.zeros((96, 128, 4), np.uint8), "(96, 128, 4) uint8"),
])
def test_an_image_that_is_not_rgb_uint8(predictor, image, got):
    _, pts, calib = frame(cam(128, 96))
    with pytest.raises(ValueError) as e:
        predictor(image, pts, calib)
    assert str(e.value) == f"image must be (H, W, 3) uint8 RGB, got {got}"


def test_an_image_of_another_size_than_its_calib(predictor):
    image, pts, _ = frame(cam(128, 96))
    with pytest.raises(ValueError) as e:
        predictor(image, pts, cam(160, 120))
    assert str(e.value) == ("image is 128x96 but its calib says image_size [160, 120]; pass the calib "
                            "of this camera at this resolution (Calib.scaled for a resized image)")


@pytest.mark.parametrize("shape", [(12,), (6, 2), (2, 3, 4)])
def test_a_scan_that_is_not_n_by_3_or_more(predictor, shape):
    image, _, calib = frame(cam(128, 96))
    with pytest.raises(ValueError) as e:
        predictor(image, np.ones(shape, np.float32), calib)
    assert str(e.value) == f"points must be the raw (N, 4) scan, got shape {shape}"


def test_a_scan_of_three_columns_is_taken(predictor):
    image, pts, calib = frame(cam(128, 96))
    three = predictor(image, np.ascontiguousarray(pts[:, :3]), calib)
    assert three.points_in_view > 0 and three.point_prob.shape == (len(pts),)


@pytest.mark.parametrize("precision, dtype", [("32", torch.float32), ("16-mixed", torch.float16),
                                              ("bf16-mixed", torch.bfloat16)])
def test_forward_runs_under_the_precision_it_names(precision, dtype):
    p = Predictor(build_network(tiny_cfg("dual_stream")), NET, device="cpu", precision=precision)
    out = p.forward(torch.zeros(1, 3, 64, 96), torch.zeros(1, 5, 64, 96))
    assert out.dtype == dtype


def test_forward_uses_the_network_it_is_handed():
    torch.manual_seed(0)
    own, other = build_network(tiny_cfg("dual_stream")).eval(), build_network(tiny_cfg("dual_stream")).eval()
    p = Predictor(own, NET, device="cpu")
    x, lid = torch.rand(1, 3, 64, 96), torch.rand(1, 5, 64, 96)
    with torch.inference_mode():
        mine, theirs = own(x, lid), other(x, lid)
        assert not torch.allclose(mine, theirs)
        assert torch.equal(p.forward(x, lid), mine)
        assert torch.equal(p.forward(x, lid, other), theirs)
        assert torch.equal(p.forward(x, lid, None), mine)
