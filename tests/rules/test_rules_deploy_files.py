"""Rules of the deploy path and the folder format that the mutation run (issue 23) found untested.

Each expected value is worked out here by hand: an older checkpoint's training size read from
its run's ``config.yaml``, the map's cell centres, what ``write_calib_yaml`` writes (and leaves
out), and the ego-mask error's list of bad values."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import yaml

from tests.test_module import tiny_cfg
from tests.test_predictor import NET, save_ckpt
from trav.data import Calib
from trav.datasets.folder import read_calib_yaml, read_ego_mask, write_calib_yaml
from trav.deploy.checkpoint import CheckpointError, load_network
from trav.deploy.mapping import TraversabilityMap
from trav.errors import DataError
from trav.io import write_png
from trav.models.module import TravLightningModule


@pytest.fixture(scope="module")
def old_checkpoint(tmp_path_factory):
    """A checkpoint as trav wrote them before the training size was a hyper-parameter: none in
    the file, the size in ``<run>/config.yaml`` two folders up (``<run>/checkpoints/last.ckpt``)."""
    run = tmp_path_factory.mktemp("run")
    (run / "checkpoints").mkdir()
    module = TravLightningModule(tiny_cfg("dual_stream"), {"name": "refined"}, image_size=NET)
    path = save_ckpt(module, run / "checkpoints" / "last.ckpt")
    ck = torch.load(str(path), weights_only=True)
    ck["hyper_parameters"]["image_size"] = None
    torch.save(ck, str(path))
    return run, path


def test_an_old_checkpoint_takes_its_runs_training_size(old_checkpoint):
    run, path = old_checkpoint
    (run / "config.yaml").write_text(yaml.safe_dump({"train": {"image_size": [80, 48]}}))
    net = load_network(path)
    assert net.image_size == (80, 48)
    # the run's size wins over the caller's fallback, which is for checkpoints with neither
    assert load_network(path, image_size=(64, 32)).image_size == (80, 48)


def test_an_old_checkpoint_without_a_size_in_its_run_config(old_checkpoint):
    run, path = old_checkpoint
    (run / "config.yaml").write_text(yaml.safe_dump({"train": {"epochs": 2}}))
    with pytest.raises(CheckpointError, match="records no training image size"):
        load_network(path)
    assert load_network(path, image_size=(64, 32)).image_size == (64, 32)
    (run / "config.yaml").unlink()
    assert load_network(path, image_size=(64, 32)).image_size == (64, 32)


def test_cell_centres_are_half_a_cell_in_from_the_origin():
    m = TraversabilityMap(size=1.0, resolution=0.25)
    m._move_to(10.5, -1.5)  # centred on the robot at (10.5, -1.5): the 4-cell grid's corner at (10, -2)
    assert m.origin == (10.0, -2.0)
    x, y = m.cell_centres()
    assert x.shape == y.shape == (m.n, m.n) == (4, 4)
    np.testing.assert_allclose(x[0], [10.125, 10.375, 10.625, 10.875])  # columns: x
    np.testing.assert_allclose(y[:, 0], [-1.875, -1.625, -1.375, -1.125])  # rows: y
    np.testing.assert_allclose(x[:, 2], 10.625)
    np.testing.assert_allclose(y[3], -1.125)


def _calib(**kw) -> Calib:
    K = np.array([[100.0, 0, 64], [0, 100.0, 48], [0, 0, 1]])
    return Calib(K=K, T_cam_lidar=np.eye(4), image_size=(128, 96), **kw)


def test_write_calib_yaml_writes_what_it_must_and_nothing_else(tmp_path):
    path = tmp_path / "calib.yaml"
    write_calib_yaml(path, _calib())
    text = path.read_text()
    data = yaml.safe_load(text)
    assert list(data) == ["K", "T_cam_lidar", "image_size"]  # in this order: K first, for a reader
    assert text.startswith("K:")
    # a pinhole calibration without extras leaves the optional keys out
    assert "distortion_model" not in data and "lidar_height" not in data and "T_base_lidar" not in data

    T_bl = np.eye(4)
    T_bl[2, 3] = 0.6
    fish = _calib(dist=np.array([0.1, -0.02, 0.003, 0.0]), distortion_model="equidistant", lidar_height=1.25,
                  T_base_lidar=T_bl)
    write_calib_yaml(path, fish)
    data = yaml.safe_load(path.read_text())
    assert list(data) == ["K", "T_cam_lidar", "image_size", "dist", "distortion_model", "lidar_height",
                          "T_base_lidar"]
    assert data["distortion_model"] == "equidistant" and data["lidar_height"] == 1.25
    back = read_calib_yaml(path)
    assert back.distortion_model == "equidistant" and back.lidar_height == pytest.approx(1.25)
    np.testing.assert_allclose(back.dist, fish.dist)
    np.testing.assert_allclose(back.T_base_lidar, T_bl)
    assert tuple(back.image_size) == (128, 96)


def test_the_ego_mask_error_lists_at_most_five_bad_values(tmp_path):
    m = np.zeros((4, 8), np.uint8)
    m[0, :7] = [1, 2, 3, 4, 5, 6, 7]  # seven anti-aliased values
    write_png(tmp_path / "ego_mask.png", m)
    with pytest.raises(DataError, match=r"\[1, 2, 3, 4, 5\]; save it without anti-aliasing") as e:
        read_ego_mask(tmp_path / "ego_mask.png", (8, 4))
    assert "6" not in str(e.value).split("[1, 2, 3, 4, 5]")[1].split(";")[0]


def test_checkpoint_threshold_names_the_setting_that_gave_the_path(tmp_path):
    from trav.deploy.checkpoint import CheckpointNotFoundError, checkpoint_threshold

    with pytest.raises(CheckpointNotFoundError, match=r"missing\.ckpt: checkpoint not found .*; pass map\.checkpoint=PATH$"):
        checkpoint_threshold(tmp_path / "missing.ckpt", source="map.checkpoint=PATH")
    with pytest.raises(CheckpointNotFoundError, match=r"pass predict\.checkpoint=PATH$"):
        checkpoint_threshold(tmp_path / "missing.ckpt")  # the default setting
    with pytest.raises(CheckpointNotFoundError, match=r"is a folder, not a checkpoint file; .* as --ckpt$"):
        checkpoint_threshold(tmp_path, source="--ckpt")


def test_the_eval_record_is_the_threshold_f1_and_split_exactly(old_checkpoint, tmp_path):
    from trav.deploy.checkpoint import EVAL_KEY, checkpoint_threshold, store_eval_threshold

    _, src = old_checkpoint
    path = tmp_path / "last.ckpt"
    path.write_bytes(src.read_bytes())
    assert store_eval_threshold(path, np.float32(0.375), f1=0.9, split="val") == path
    rec = torch.load(str(path), weights_only=True)[EVAL_KEY]
    assert rec == {"threshold": 0.375, "f1": 0.9, "split": "val"}
    assert type(rec["threshold"]) is float and type(rec["split"]) is str
    assert checkpoint_threshold(path) == 0.375
    assert not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())


class _NotAllowlisted:
    """An object ``torch.load(weights_only=True)`` refuses to unpickle."""


def test_an_eval_record_that_cannot_go_into_the_file_goes_beside_it(old_checkpoint, tmp_path, caplog):
    import json
    import logging

    from trav.deploy.checkpoint import store_eval_threshold, stored_threshold

    _, src = old_checkpoint
    ck = torch.load(str(src), weights_only=True)
    ck["extra"] = _NotAllowlisted()  # e.g. a callback's state: weights_only will not rewrite it
    path = tmp_path / "odd.ckpt"
    torch.save(ck, str(path))
    before = path.read_bytes()
    with caplog.at_level(logging.WARNING, logger="trav.deploy"):
        side = store_eval_threshold(path, 0.625, f1=0.8, split="test")
    assert side == tmp_path / "odd.ckpt.eval.json"
    assert json.loads(side.read_text()) == {"threshold": 0.625, "f1": 0.8, "split": "test"}
    assert path.read_bytes() == before  # the checkpoint itself is untouched
    assert not (tmp_path / ".odd.ckpt.tmp").exists()
    msg = [r.getMessage() for r in caplog.records if r.name == "trav.deploy"]
    assert len(msg) == 1 and msg[0].startswith(f"{path}: cannot rewrite (") and msg[0].endswith(f"threshold written to {side}")
    assert "UnpicklingError" in msg[0] or "weights_only" in msg[0] or "Unsupported" in msg[0], msg[0]
    assert stored_threshold({}, path) == 0.625  # read back from the sidecar
