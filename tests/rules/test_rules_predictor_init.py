"""The predictor's defaults and device (``Predictor.__init__``, ``resolve_device``): 0.5 as
the threshold and ``auto`` as the device where none is given, ``auto`` picking CUDA where torch
sees a GPU (checked by telling torch it sees one: building a ``torch.device`` needs no GPU), the
network moved to the device asked for, and a network without a LiDAR branch (no
``uses_lidar`` attribute at all) run on the image alone."""

from __future__ import annotations

import torch
from torch import nn

from tests.rules.test_rules_predictor_buffers import NET, cam, frame
from tests.test_module import tiny_cfg
from trav.deploy.checkpoint import build_network
from trav.deploy.predictor import Predictor, resolve_device


def test_auto_is_cuda_where_torch_sees_a_gpu(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("auto") == torch.device("cuda")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == torch.device("cpu")
    assert resolve_device("cuda:1") == torch.device("cuda", 1)


def test_defaults_threshold_and_device(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    p = Predictor(build_network(tiny_cfg("dual_stream")), NET)
    assert p.threshold == 0.5 and p.device == torch.device("cpu") and p.precision == "32"


def test_the_network_moves_to_the_device():
    p = Predictor(build_network(tiny_cfg("dual_stream")), NET, device="meta")
    assert {q.device.type for q in p.model.parameters()} == {"meta"}
    assert not p.model.training


class ImageOnly(nn.Module):
    """A network with an image encoder and no ``uses_lidar`` attribute."""

    def __init__(self):
        super().__init__()
        self.image_encoder = build_network(tiny_cfg("dual_stream")).image_encoder
        self.head = nn.Conv2d(3, 1, 1)

    def forward(self, image, lidar):
        assert lidar is None  # the predictor gives no LiDAR input to a network without the branch
        return self.head(image)


def test_a_network_without_uses_lidar_runs_on_the_image_alone():
    p = Predictor(ImageOnly(), NET, device="cpu")
    assert p.uses_lidar is False
    pred = p(*frame(cam(144, 96)))
    assert pred.prob.shape == (96, 144)
