"""deploy.Predictor on a tiny checkpoint trained here, against the training data's own inputs."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import lightning.pytorch as pl
import numpy as np
import pytest
import torch

from tests.conftest import write_folder_drive
from tests.test_module import ContractDataset, tiny_cfg, trainer
from trav.datasets.datamodule import LabelledFrames
from trav.datasets.folder import FolderDataset
from trav.deploy.checkpoint import EVAL_KEY, CheckpointError, load_network, store_eval_threshold
from trav.deploy.predictor import Predictor
from trav.geometry.camera_plane import lidar_camera_plane
from trav.geometry.projection import project_points
from trav.models.image_encoder import image_normalization
from trav.models.module import TravLightningModule
from trav.registry import MODELS

CAM = (128, 96)  # the drive's camera (W, H) ...
NET = (96, 64)  # ... and the network's training size (W, H): the predictor resizes both ways


def save_ckpt(module: TravLightningModule, path: Path) -> Path:
    """What Lightning writes, minus the loops: state dict and hyper-parameters."""
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams),
                "pytorch-lightning_version": pl.__version__}, str(path))
    return path


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """A dual_stream network trained for two steps by a real Trainer, checkpointed."""
    tmp = tmp_path_factory.mktemp("ckpt")
    pl.seed_everything(0)
    module = TravLightningModule(tiny_cfg("dual_stream"), {"name": "refined"}, image_size=NET)
    t = trainer(tmp, max_epochs=1, limit_val_batches=0)
    t.fit(module, torch.utils.data.DataLoader(ContractDataset(4), batch_size=2))
    t.save_checkpoint(tmp / "last.ckpt")
    return tmp / "last.ckpt"


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    root = write_folder_drive(tmp_path_factory.mktemp("drive"), seqs=("s0",), n_frames=3, W=CAM[0], H=CAM[1])
    return FolderDataset(root=str(root)).sequences("all")[0]


def test_frame_inputs_are_the_old_training_formula(drive):
    """The shared input function changed nothing in what the datamodule yields."""
    mean, std = image_normalization("tf_efficientnet_lite0")
    item = LabelledFrames([drive], None, image_size=NET, mean=mean, std=std)[1]
    frame = drive[1]
    image = cv2.resize(frame.image, NET, interpolation=cv2.INTER_AREA)
    lidar = lidar_camera_plane(frame.points, frame.calib.scaled(NET[0] / CAM[0], NET[1] / CAM[1]))
    m, s = (np.asarray(v, np.float32).reshape(3, 1, 1) for v in (mean, std))
    img = (image.astype(np.float32).transpose(2, 0, 1) / 255.0 - m) / s
    assert np.array_equal(item["image"].numpy(), img)
    assert np.array_equal(item["lidar"].numpy(), lidar) and (lidar[4] > 0).sum() > 20


def test_prediction_is_the_trained_network_on_the_training_inputs(trained, drive):
    pred_ = Predictor.from_checkpoint(trained, device="cpu")
    assert pred_.size == NET and pred_.threshold == 0.5  # no eval stage ran: 0.5
    frame = drive[0]
    p = pred_(frame.image, frame.points, frame.calib)
    assert p.prob.shape == (CAM[1], CAM[0]) and p.prob.dtype == np.float32
    assert 0 <= p.prob.min() and p.prob.max() <= 1
    assert p.point_prob.shape == (len(frame.points),) and p.point_prob.dtype == np.float32
    # the network-size probability equals the module on the datamodule's item for this frame
    module = TravLightningModule.load_from_checkpoint(str(trained), map_location="cpu").eval()
    mean, std = image_normalization("tf_efficientnet_lite0")
    item = LabelledFrames([drive], None, image_size=NET, mean=mean, std=std)[0]
    with torch.no_grad():
        ref = torch.sigmoid(module(item["image"][None], item["lidar"][None]))[0, 0].numpy()
    small = pred_._buf["host_prob"].numpy()
    np.testing.assert_allclose(small, ref, atol=1e-6)
    np.testing.assert_allclose(p.prob, cv2.resize(ref, CAM, interpolation=cv2.INTER_LINEAR), atol=1e-5)
    # per point: in-view points carry the probability of their pixel, the rest NaN
    seen = np.isfinite(p.point_prob)
    assert p.points_in_view == seen.sum() > 20
    proj = project_points(frame.points, frame.calib.scaled(NET[0] / CAM[0], NET[1] / CAM[1]), occlusion=True)
    np.testing.assert_array_equal(seen, proj.valid)
    pix = proj.pixels[proj.valid]
    np.testing.assert_array_equal(p.point_prob[seen], small[pix[:, 1], pix[:, 0]])
    assert np.all((p.point_prob[seen] >= 0) & (p.point_prob[seen] <= 1))


def test_point_prob_rows_align_with_the_raw_scan_nan_records_included(trained, drive):
    pred_ = Predictor.from_checkpoint(trained, device="cpu")
    frame = drive[0]
    pts = frame.points.copy()
    raw = np.concatenate([pts[:5], np.full((3, 4), np.nan, np.float32),
                          np.array([[-5.0, 0.0, -1.0, 0.5]], np.float32), pts[5:]])  # NaN + behind
    p = pred_(frame.image, raw, frame.calib)
    q = pred_(frame.image, pts, frame.calib)
    assert p.point_prob.shape == (len(raw),)
    assert np.isnan(p.point_prob[5:9]).all()  # NaN records and the point behind the camera
    np.testing.assert_array_equal(np.concatenate([p.point_prob[:5], p.point_prob[9:]]), q.point_prob)
    np.testing.assert_array_equal(p.prob, q.prob)


def test_stream_reuses_its_buffers(trained, drive):
    pred_ = Predictor.from_checkpoint(trained, device="cpu")
    out = list(pred_.stream(drive))
    assert len(out) == len(drive)
    ptrs = {n: (b.data_ptr() if isinstance(b, torch.Tensor) else b.ctypes.data) for n, b in pred_._buf.items()}
    pairs = list(pred_.stream(drive, frames=True))
    assert [f.index for f, _ in pairs] == [0, 1, 2]
    assert ptrs == {n: (b.data_ptr() if isinstance(b, torch.Tensor) else b.ctypes.data) for n, b in pred_._buf.items()}
    np.testing.assert_array_equal(pairs[2][1].prob, out[2].prob)
    assert out[0].prob is not out[1].prob  # returned arrays are the caller's to keep


def test_no_point_in_view_still_predicts(trained, drive):
    pred_ = Predictor.from_checkpoint(trained, device="cpu")
    frame = drive[0]
    behind = frame.points.copy()
    behind[:, 0] *= -1  # every point behind the camera
    assert pred_(frame.image, frame.points, frame.calib).points_in_view > 0  # fills the buffers
    p = pred_(frame.image, behind, frame.calib)
    assert p.points_in_view == 0 and np.isnan(p.point_prob).all()
    assert np.isfinite(p.prob).all()
    assert pred_._buf["host_lidar"].abs().sum() == 0  # the reused LiDAR input was emptied
    assert pred_(frame.image, np.zeros((0, 4), np.float32), frame.calib).point_prob.shape == (0,)


def test_image_size_that_differs_from_its_calib_is_one_clear_error(trained, drive):
    pred_ = Predictor.from_checkpoint(trained, device="cpu")
    frame = drive[0]
    with pytest.raises(ValueError, match="image is 64x48 but its calib says image_size \\[128, 96\\]"):
        pred_(frame.image[::2, ::2].copy(), frame.points, frame.calib)


def test_threshold_from_the_eval_stage(trained, tmp_path, monkeypatch):
    ckpt = tmp_path / "x.ckpt"
    ckpt.write_bytes(trained.read_bytes())
    store_eval_threshold(ckpt, 0.37, f1=0.8, split="test")
    assert torch.load(str(ckpt), weights_only=True)[EVAL_KEY]["threshold"] == pytest.approx(0.37)
    assert Predictor.from_checkpoint(ckpt, device="cpu").threshold == pytest.approx(0.37)
    assert Predictor.from_checkpoint(ckpt, device="cpu", threshold=0.6).threshold == 0.6
    # the checkpoint still loads and resumes in Lightning
    module = TravLightningModule.load_from_checkpoint(str(ckpt), map_location="cpu")
    t = trainer(tmp_path, max_epochs=2, limit_val_batches=0)
    t.fit(module, torch.utils.data.DataLoader(ContractDataset(4), batch_size=2), ckpt_path=str(ckpt))
    assert t.current_epoch == 2
    # where the checkpoint cannot be rewritten, the threshold goes beside it
    y = tmp_path / "y.ckpt"
    shutil.copy(trained, y)

    def refuse(*a):
        raise PermissionError("read-only file system")

    monkeypatch.setattr("trav.deploy.checkpoint.os.replace", refuse)
    assert store_eval_threshold(y, 0.42, f1=0.7, split="test") == tmp_path / "y.ckpt.eval.json"
    assert EVAL_KEY not in torch.load(str(y), weights_only=True) and not (tmp_path / ".y.ckpt.tmp").exists()
    assert Predictor.from_checkpoint(y, device="cpu").threshold == pytest.approx(0.42)


@pytest.mark.parametrize("name", MODELS.names())
def test_every_registered_model_loads(tmp_path, name, drive):
    torch.manual_seed(0)
    module = TravLightningModule(tiny_cfg(name), {"name": "refined"}, image_size=NET).eval()
    pred_ = Predictor.from_checkpoint(save_ckpt(module, tmp_path / "m.ckpt"), device="cpu")
    frame = drive[0]
    p = pred_(frame.image, frame.points, frame.calib)
    lidar = pred_._buf["lidar"] if getattr(module.model, "uses_lidar", False) else None
    with torch.no_grad():
        ref = torch.sigmoid(module(pred_._buf["image"], lidar))[0, 0]
    torch.testing.assert_close(pred_._buf["host_prob"], ref)
    assert p.prob.shape == (CAM[1], CAM[0])


def test_bf16_autocast_is_close_to_fp32(trained, drive):
    frame = drive[0]
    p32 = Predictor.from_checkpoint(trained, device="cpu")(frame.image, frame.points, frame.calib)
    p16 = Predictor.from_checkpoint(trained, device="cpu", precision="bf16-mixed")(frame.image, frame.points, frame.calib)
    assert np.abs(p16.prob - p32.prob).max() < 0.05
    with pytest.raises(ValueError, match="precision must be one of"):
        Predictor.from_checkpoint(trained, device="cpu", precision="fp8")


def test_bad_checkpoints_give_one_clear_error(tmp_path, trained):
    with pytest.raises(FileNotFoundError, match="nope.ckpt: checkpoint not found"):
        Predictor.from_checkpoint(tmp_path / "nope.ckpt")
    other = tmp_path / "other.ckpt"
    torch.save({"state_dict": {"w": torch.zeros(3)}, "hyper_parameters": {"lr": 1}}, other)
    with pytest.raises(CheckpointError, match="other.ckpt: not a trav checkpoint"):
        Predictor.from_checkpoint(other)
    (tmp_path / "text.ckpt").write_text("hello")
    with pytest.raises(CheckpointError, match="text.ckpt: not a trav checkpoint"):
        Predictor.from_checkpoint(tmp_path / "text.ckpt")
    ck = torch.load(str(trained), weights_only=True)
    ck["hyper_parameters"]["model_cfg"] = {**ck["hyper_parameters"]["model_cfg"], "name": "gone_net"}
    torch.save(ck, tmp_path / "renamed.ckpt")
    with pytest.raises(CheckpointError, match="model config 'gone_net' is not one this trav version builds"):
        Predictor.from_checkpoint(tmp_path / "renamed.ckpt")
    ck = torch.load(str(trained), weights_only=True)
    ck["hyper_parameters"]["model_cfg"]["lidar_encoder"]["channels"] = [8, 8, 16, 16, 16, 32]
    torch.save(ck, tmp_path / "resized.ckpt")
    with pytest.raises(CheckpointError, match="weights do not fit model 'dual_stream'"):
        Predictor.from_checkpoint(tmp_path / "resized.ckpt")
    ck = torch.load(str(trained), weights_only=True)
    ck["hyper_parameters"]["image_size"] = None
    torch.save(ck, tmp_path / "old.ckpt")
    with pytest.raises(CheckpointError, match="records no training image size"):
        load_network(tmp_path / "old.ckpt")
    assert load_network(tmp_path / "old.ckpt", image_size=(64, 32)).image_size == (64, 32)


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
@pytest.mark.parametrize("precision", ["32", "16-mixed", "bf16-mixed"])
def test_cuda_agrees_with_the_cpu(trained, drive, precision):
    frame = drive[0]
    cpu = Predictor.from_checkpoint(trained, device="cpu")(frame.image, frame.points, frame.calib)
    gpu = Predictor.from_checkpoint(trained, device="cuda", precision=precision)
    p = gpu(frame.image, frame.points, frame.calib)
    assert gpu._buf["image"].is_cuda and gpu._buf["host_image"].is_pinned()
    assert np.abs(p.prob - cpu.prob).max() < (1e-4 if precision == "32" else 0.05)
    np.testing.assert_array_equal(np.isnan(p.point_prob), np.isnan(cpu.point_prob))


def test_another_aspect_ratio_is_said_once(trained, drive, caplog):
    """CAM 128x96 (4:3) into NET 96x64 (3:2): the squash is logged once per camera size."""
    p = Predictor.from_checkpoint(trained, device="cpu")
    with caplog.at_level("WARNING", logger="trav.deploy"):
        for frame in drive:
            p(frame.image, frame.points, frame.calib)
    msgs = [r.getMessage() for r in caplog.records if "aspect" in r.getMessage()]
    assert len(msgs) == 1 and "camera 128x96 (aspect 1.333) is resized to the network's 96x64 (aspect 1.500)" in msgs[0]
    assert "squashed 11% vertically" in msgs[0]
