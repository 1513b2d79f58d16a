"""trav.tools.export: TorchScript and ONNX files that match the eager network on a real frame."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

from tests.conftest import REPO, write_folder_drive
from tests.test_predictor import CAM, NET, trained  # noqa: F401  (the tiny checkpoint fixture)
from trav.tools.export import export, main


@pytest.fixture
def run_dir(tmp_path, trained) -> Path:  # noqa: F811
    """A run folder as stages=[train] leaves it: config.yaml + checkpoints/last.ckpt."""
    root = write_folder_drive(tmp_path / "drive", W=CAM[0], H=CAM[1])
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    shutil.copy(trained, run / "checkpoints" / "last.ckpt")
    (run / "config.yaml").write_text(yaml.safe_dump(
        {"dataset": {"name": "folder", "root": str(root)}, "train": {"image_size": list(NET)}}))
    return run


@pytest.mark.parametrize("fmt", ["torchscript", "onnx"])
def test_export_matches_the_eager_model_on_a_real_frame(run_dir, tmp_path, fmt):
    if fmt == "onnx":
        pytest.importorskip("onnxruntime")
    r = export(run_dir / "checkpoints" / "last.ckpt", tmp_path / f"net.{fmt}", fmt)
    assert r["on"].startswith("frame s1_0000 of")  # the test split's first frame
    assert r["max_abs_diff"] < 1e-4
    m = r["metadata"]  # read back from the written file
    assert m["input_size"] == list(NET) and m["inputs"] == ["image", "lidar"]
    assert len(m["mean"]) == 3 and m["model"] == "dual_stream" and m["threshold"] == 0.5
    if fmt == "torchscript":  # self-contained: runs without trav's classes
        ts = torch.jit.load(str(tmp_path / "net.torchscript"))
        out = ts(torch.zeros(1, 3, NET[1], NET[0]), torch.zeros(1, 5, NET[1], NET[0]))
        assert out.shape == (1, 1, NET[1], NET[0])


def test_cli_prints_the_difference_and_fails_above_tol(run_dir, tmp_path, capsys):
    ckpt = run_dir / "checkpoints" / "last.ckpt"
    assert main([str(ckpt), str(tmp_path / "a.pt")]) == 0
    out = capsys.readouterr().out
    assert "max |exported - eager| = " in out and "inputs ['image', 'lidar'] at 96x64" in out
    assert main([str(ckpt), str(tmp_path / "b.pt"), "--tol", "0"]) == 1
    assert main([str(tmp_path / "missing.ckpt"), str(tmp_path / "c.pt")]) == 1  # one line, trav: error:
    assert "missing.ckpt: checkpoint not found" in capsys.readouterr().err


def test_without_a_run_config_it_says_so(tmp_path, trained):  # noqa: F811
    r = export(trained, tmp_path / "x.pt", "torchscript")
    assert r["on"].startswith("a random input (no run config") and r["max_abs_diff"] < 1e-4


def test_module_entry_point(run_dir, tmp_path):
    onnx = pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    res = subprocess.run([sys.executable, "-m", "trav.tools.export", str(run_dir / "checkpoints" / "last.ckpt"),
                          str(tmp_path / "n.onnx"), "--format", "onnx"], cwd=REPO, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "max |exported - eager|" in res.stdout
    meta = json.loads(onnx.load(str(tmp_path / "n.onnx")).metadata_props[0].value)
    assert meta["input_size"] == list(NET)


def test_image_only_network_exports_with_the_image_input_alone(tmp_path):
    from tests.test_module import tiny_cfg
    from tests.test_predictor import save_ckpt
    from trav.models.module import TravLightningModule

    torch.manual_seed(0)
    module = TravLightningModule(tiny_cfg("image_only"), {"name": "refined"}, image_size=NET)
    r = export(save_ckpt(module, tmp_path / "io.ckpt"), tmp_path / "io.pt", "torchscript")
    assert r["metadata"]["inputs"] == ["image"] and r["max_abs_diff"] < 1e-4
    assert torch.jit.load(str(tmp_path / "io.pt"))(torch.zeros(1, 3, NET[1], NET[0])).shape == (1, 1, NET[1], NET[0])
