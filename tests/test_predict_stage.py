"""stages=[predict] on a drive without GT and poses, after eval, and after an in-memory training."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from tests.conftest import write_folder_drive
from tests.synthetic_tiny import TINY_OVERRIDES
from tests.test_predictor import CAM, NET, trained  # noqa: F401  (the tiny checkpoint fixture)
from trav.datasets.folder import FolderDataset
from trav.deploy.predictor import Predictor
from trav.run import CONF_DIR, run


def _cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def bare_drive(root: Path) -> Path:
    """A recorded drive as a robot gives it: no gt/, no classes/, no poses.txt, no splits.yaml;
    the last frame's scan has no point in front of the camera."""
    write_folder_drive(root, seqs=("d0",), n_frames=4, W=CAM[0], H=CAM[1], with_poses=False)
    for p in ("splits.yaml", "classes.yaml", "d0/classes", "d0/point_classes"):
        (shutil.rmtree if (root / p).is_dir() else Path.unlink)(root / p)
    scan = root / "d0" / "lidar" / "0003.bin"
    pts = np.fromfile(scan, "<f4").reshape(-1, 4)
    pts[:, 0] *= -1  # all behind the LiDAR (and the camera)
    pts.tofile(scan)
    np.zeros((10, 4), "<f4").tofile(root / "d0" / "lidar" / "0002.bin")  # all no-returns: no point at all
    return root


def test_predict_on_a_drive_without_gt_or_poses(tmp_path, trained):  # noqa: F811
    root = bare_drive(tmp_path / "drive")
    out = tmp_path / "run"
    m = run(_cfg("stages=[predict]", "dataset=folder", f"dataset.root={root}",
                 f"predict.checkpoint={trained}", "predict.device=cpu"), out)
    # 0003: no point in view; 0002: an all-zero scan (no point at all): both predicted, counted
    assert m["predict/frames"] == 4 and m["predict/frames_without_points"] == 2
    assert m["predict/ms_per_frame"] > 0 and m["predict/fps"] == pytest.approx(1000 / m["predict/ms_per_frame"])
    assert m["predict/threshold"] == 0.5  # no eval stage ever ran on this checkpoint
    assert json.loads((out / "metrics.json").read_text())["predict/frames"] == 4
    pngs = sorted(p.name for p in (out / "predictions" / "d0").glob("*.png"))
    assert pngs == ["0000.png", "0001.png", "0002.png", "0003.png"]
    # the PNG is the predictor's probability x 255 at the camera's resolution
    seq = FolderDataset(root=str(root)).sequences("all")[0]
    p = Predictor.from_checkpoint(trained, device="cpu")(seq[1].image, seq[1].points, seq[1].calib)
    png = cv2.imread(str(out / "predictions" / "d0" / "0001.png"), cv2.IMREAD_UNCHANGED)
    assert png.shape == (CAM[1], CAM[0]) and png.dtype == np.uint8
    assert np.abs(png.astype(int) - np.rint(p.prob * 255)).max() <= 1
    figs = sorted(p.name for p in (out / "figures").glob("predict_*.png"))
    assert figs == ["predict_d0_0000.png", "predict_d0_0003.png"]  # predict.figures=2, spread
    cap = cv2.VideoCapture(str(out / "predictions" / "d0.mp4"))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 4


def test_threshold_comes_from_the_eval_stage(tmp_path, trained):  # noqa: F811
    root = write_folder_drive(tmp_path / "drive", W=CAM[0], H=CAM[1])
    ckpt = tmp_path / "net.ckpt"
    shutil.copy(trained, ckpt)
    common = ["dataset=folder", f"dataset.root={root}", f"train.image_size=[{NET[0]},{NET[1]}]",
              "eval.figures=0", "predict.figures=0", "predict.video=false", "predict.device=cpu"]
    m = run(_cfg("stages=[eval,predict]", f"eval.checkpoint={ckpt}", f"predict.checkpoint={ckpt}",
                 *common), tmp_path / "a")
    assert m["eval/threshold"] != 0.5  # so that the next line tells the two sources apart
    assert m["predict/threshold"] == pytest.approx(m["eval/threshold"])
    assert m["predict/frames"] == 5  # the test split
    assert not (tmp_path / "a" / "figures").exists() or not list((tmp_path / "a" / "figures").glob("predict_*"))
    # an explicit threshold wins; dataset.sequences picks the sequences
    m2 = run(_cfg("stages=[predict]", f"predict.checkpoint={ckpt}", "predict.threshold=0.25",
                  "dataset.sequences=[s0,s1]", *common), tmp_path / "b")
    assert m2["predict/threshold"] == 0.25 and m2["predict/frames"] == 10


def test_missing_checkpoint_says_what_to_do(tmp_path):
    root = bare_drive(tmp_path / "drive")
    with pytest.raises(FileNotFoundError, match="set predict.checkpoint=PATH"):
        run(_cfg("stages=[predict]", "dataset=folder", f"dataset.root={root}"), tmp_path / "run")


def test_after_training_in_the_same_run(tmp_path):
    """label -> train (fast_dev_run: no checkpoint file) -> eval -> predict on the tiny world:
    the in-memory network with the eval stage's threshold."""
    m = run(_cfg(*TINY_OVERRIDES, f"dataset.root={tmp_path / 'world'}",
                 f"paths.labels_dir={tmp_path / 'labels'}", "stages=[label,train,eval,predict]",
                 "train.image_size=[96,64]", "train.batch_size=2", "trainer.fast_dev_run=true",
                 "label.figures=0", "eval.figures=0", "predict.figures=1", "predict.video=false",
                 "~logger"), tmp_path / "run")
    assert m["predict/threshold"] == pytest.approx(m["eval/threshold"])
    assert m["predict/frames"] == 3
    assert len(list((tmp_path / "run" / "predictions").rglob("*.png"))) == 3
