"""Issue 10's "Done when", end to end on a tiny synthetic world: the main command (label, train,
eval), then stages=[predict,map] with that checkpoint on a copy of the test drive without GT,
stages=[predict,map] on the synthetic world itself (map/iou), and the export of both formats
(the difference from the eager model printed, below 1e-4)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.synthetic_tiny import TINY_OVERRIDES
from tests.test_run import compose_cfg
from trav.run import run
from trav.stages.context import build_dataset

QUIET = ["label.figures=0", "eval.figures=0", "predict.figures=2", "predict.device=cpu", "map.device=cpu",
         "~logger", "train.pretrain_lidar.enabled=false"]


@pytest.fixture(scope="module")
def main_run(tmp_path_factory) -> tuple[Path, list[str], dict]:
    """The main command at the tiniest size: (run dir, the world's overrides, its metrics)."""
    tmp = tmp_path_factory.mktemp("flow")
    world = [*TINY_OVERRIDES, f"dataset.root={tmp / 'world'}", f"paths.labels_dir={tmp / 'labels'}",
             "train.image_size=[96,64]", "train.batch_size=2"]
    out = tmp / "main"
    m = run(compose_cfg([*world, *QUIET, "trainer.max_epochs=1"]), out)
    assert (out / "checkpoints" / "last.ckpt").is_file() and "eval/threshold" in m
    return out, world, m


def robot_drive(cfg, dest: Path) -> tuple[Path, str]:
    """A copy of the world's test drive as a robot records it: gt/, classes/ and per-point
    classes removed (it is already in the folder format)."""
    ds = build_dataset(cfg.dataset)
    name = ds.sequence_names("test")[0]
    src = next(p for p in Path(cfg.dataset.root).rglob(name) if p.is_dir())
    shutil.copytree(src, dest / name)
    for sub in ("gt", "classes", "point_classes"):
        shutil.rmtree(dest / name / sub, ignore_errors=True)
    return dest, name


def test_predict_and_map_on_a_drive_without_gt(main_run, tmp_path):
    out, world, m0 = main_run
    ckpt = out / "checkpoints" / "last.ckpt"
    root, seq = robot_drive(compose_cfg(world), tmp_path / "drive")
    assert not (root / seq / "gt").exists()
    run_dir = tmp_path / "deploy"
    m = run(compose_cfg(["stages=[predict,map]", f"predict.checkpoint={ckpt}", "dataset=folder",
                         f"dataset.root={root}", *QUIET]), run_dir)
    n = len(list((root / seq / "images").iterdir()))
    pngs = list((run_dir / "predictions" / seq).glob("*.png"))
    assert len(pngs) == n == m["predict/frames"] == m["map/frames"] == m["map/frames_from_png"]
    assert cv2.imread(str(pngs[0]), cv2.IMREAD_UNCHANGED).dtype == np.uint8
    assert len(list((run_dir / "figures").glob(f"predict_{seq}_*.png"))) == 2
    assert (run_dir / "predictions" / f"{seq}.mp4").stat().st_size > 0
    assert (run_dir / "figures" / f"map_{seq}.png").is_file()
    z = np.load(run_dir / "map" / seq / "layers.npz")
    assert {"elevation", "variance", "geo_trav", "sem_trav", "trav", "observed_count"} <= set(z.files)
    assert np.isfinite(z["sem_trav"]).any() and np.isfinite(z["geo_trav"]).any()
    assert (run_dir / "map" / seq / "costmap.pgm").is_file() and (run_dir / "map" / seq / "costmap.yaml").is_file()
    saved = json.loads((run_dir / "metrics.json").read_text())
    assert saved["predict/fps"] > 0 and "map/ms_per_update" in saved
    # the checkpoint's best-F1 threshold (stored by the main command's eval) cuts both
    assert saved["predict/threshold"] == pytest.approx(m0["eval/threshold"])
    assert saved["map/threshold"] == pytest.approx(m0["eval/threshold"])
    assert "map/iou" not in saved  # no BEV ground truth outside the synthetic world


def test_predict_and_map_on_the_synthetic_world_scores_the_map(main_run, tmp_path):
    out, world, _ = main_run
    m = run(compose_cfg([*world, "stages=[predict,map]", f"predict.checkpoint={out / 'checkpoints' / 'last.ckpt'}",
                         *QUIET, "predict.video=false"]), tmp_path / "synth")
    for k in ("map/iou", "map/fpr", "map/fnr", "map/geo_iou", "map/sem_iou"):
        assert 0.0 <= m[k] <= 1.0, k


@pytest.mark.parametrize("fmt", ["torchscript", "onnx"])
def test_export_of_the_main_run_prints_its_difference(main_run, tmp_path, fmt, capsys):
    if fmt == "onnx":
        pytest.importorskip("onnxruntime")
    from trav.tools.export import main

    out, _, _ = main_run
    assert main([str(out / "checkpoints" / "last.ckpt"), str(tmp_path / f"net.{fmt}"), "--format", fmt]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "max |exported - eager| = " in x)
    assert float(line.split("= ")[1].split()[0]) < 1e-4 and "of " + str(out / "config.yaml") in line
