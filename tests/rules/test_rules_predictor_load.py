"""What ``Predictor.from_checkpoint`` hands on (``trav/deploy/predictor.py``): its default
device, the fallback training size for a checkpoint that records none, and a LiDAR backend
override, each seen on the predictor it builds (a tiny dual-stream network, random weights)."""

from __future__ import annotations

import pytest
import torch

from tests.test_module import tiny_cfg
from tests.test_predictor import NET, save_ckpt
from trav.deploy.checkpoint import CheckpointError
from trav.deploy.predictor import Predictor, resolve_device
from trav.models.module import TravLightningModule


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pred")
    module = TravLightningModule(tiny_cfg("dual_stream"), {"name": "refined"}, image_size=NET)
    sized = save_ckpt(module, tmp / "sized.ckpt")
    ck = torch.load(str(sized), weights_only=True)
    ck["hyper_parameters"]["image_size"] = None  # as trav wrote them before the size was kept
    unsized = tmp / "unsized.ckpt"  # no <run>/config.yaml two folders up either
    torch.save(ck, str(unsized))
    return sized, unsized


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks 'auto' on a machine without CUDA")
def test_the_default_device_is_auto(ckpts):
    assert resolve_device("auto") == torch.device("cpu")
    p = Predictor.from_checkpoint(ckpts[0])
    assert p.device == torch.device("cpu")
    assert next(p.model.parameters()).device == torch.device("cpu")


def test_the_size_fallback_reaches_a_checkpoint_without_one(ckpts):
    _, unsized = ckpts
    with pytest.raises(CheckpointError, match="records no training image size"):
        Predictor.from_checkpoint(unsized, device="cpu")
    assert Predictor.from_checkpoint(unsized, device="cpu", image_size=(64, 32)).size == (64, 32)
    # a checkpoint that records its size keeps it
    assert Predictor.from_checkpoint(ckpts[0], device="cpu", image_size=(64, 32)).size == NET


def test_the_lidar_backend_override_reaches_the_network(ckpts):
    sized, _ = ckpts
    assert Predictor.from_checkpoint(sized, device="cpu").model.lidar_encoder.backend == "dense"
    p = Predictor.from_checkpoint(sized, device="cpu", lidar_backend="auto")
    assert p.model.lidar_encoder.backend == "auto"


def test_the_device_reaches_the_predictor(ckpts):
    p = Predictor.from_checkpoint(ckpts[0], device="meta")  # not the default's cpu: it is passed on
    assert p.device == torch.device("meta")
    assert next(p.model.parameters()).device == torch.device("meta")


def test_the_errors_name_the_setting_that_gave_the_path(tmp_path):
    missing = tmp_path / "nope.ckpt"
    with pytest.raises(CheckpointError) as e:
        Predictor.from_checkpoint(missing, device="cpu")
    assert str(e.value).endswith("; pass predict.checkpoint=PATH")
    with pytest.raises(CheckpointError) as e:
        Predictor.from_checkpoint(missing, device="cpu", source="map.checkpoint=PATH")
    assert str(e.value).endswith("; pass map.checkpoint=PATH")
