"""Every error a user can cause on the deploy, export and folder-reading paths, through the real
command line: exit status 1, one line on stderr that starts with ``trav: error:`` and names the
file or key, and no traceback (issue 23). A new error path is one more row of ``CASES``.

Each row runs the command-line entry point (``trav.run.cli`` / ``trav.tools.export.main``: the
argument parsing, Hydra and the error formatting ``python -m`` runs) in this process, because a
fresh interpreter costs 5-6 s a row; the rows in ``IN_A_PROCESS`` also run as a real
``python -m`` subprocess, so the interpreter's own exit path is covered too."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from tests.conftest import write_folder_drive
from tests.test_module import tiny_cfg
from tests.test_predictor import NET, save_ckpt
from trav.deploy.checkpoint import EVAL_KEY
from trav.models.module import TravLightningModule

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    """A folder drive and every kind of bad checkpoint, made once for all rows."""
    d = tmp_path_factory.mktemp("cli_errors")
    write_folder_drive(d / "drive", seqs=("s0",), n_frames=2)
    torch.manual_seed(0)
    good = save_ckpt(TravLightningModule(tiny_cfg("dual_stream"), {"name": "refined"}, image_size=NET), d / "good.ckpt")
    (d / "empty.ckpt").write_bytes(b"")
    (d / "text.ckpt").write_text("this is a note, not a network\n")
    raw = good.read_bytes()
    (d / "trunc.ckpt").write_bytes(raw[: len(raw) // 2])
    torch.save({"state_dict": {"w": torch.zeros(3)}, "hyper_parameters": {"lr": 1}}, d / "other.ckpt")

    def variant(name: str, edit) -> None:
        ck = torch.load(str(good), weights_only=True)
        edit(ck)
        torch.save(ck, d / name)

    variant("renamed.ckpt", lambda ck: ck["hyper_parameters"]["model_cfg"].__setitem__("name", "gone_net"))
    variant("resized.ckpt", lambda ck: ck["hyper_parameters"]["model_cfg"]["lidar_encoder"].__setitem__(
        "channels", [8, 8, 16, 16, 16, 32]))
    variant("nosize.ckpt", lambda ck: ck["hyper_parameters"].__setitem__("image_size", None))
    variant("noeval.ckpt", lambda ck: ck.__setitem__(EVAL_KEY, {"f1": 0.9, "split": "val"}))
    # the map stage's 16-bit prediction PNGs
    p16 = d / "p16" / "s0"
    p16.mkdir(parents=True)
    for f in ("0000", "0001"):
        cv2.imwrite(str(p16 / f"{f}.png"), np.full((48, 64), 65535, np.uint16))
    # drives with a bad frames.txt / poses.txt
    dup = write_folder_drive(d / "dup", seqs=("s0",), n_frames=2)
    (dup / "s0" / "frames.txt").write_text("0000 0.0\n0000 0.5\n")
    back = write_folder_drive(d / "back", seqs=("s0",), n_frames=2)
    rows = np.loadtxt(back / "s0" / "poses.txt")
    rows[3, 0] = 0.05
    np.savetxt(back / "s0" / "poses.txt", rows, fmt="%.6f")
    (d / "out_dir").mkdir()
    return d


def _drive(name: str = "drive") -> list[str]:
    return ["dataset=folder", f"dataset.root={{d}}/{name}"]


# (id, module, arguments with {d} for the files folder, what the line must name)
CASES = [
    ("missing checkpoint", "trav.run", ["stages=[predict]", *_drive(), "predict.checkpoint={d}/nope.ckpt"],
     "nope.ckpt: checkpoint not found"),
    ("empty checkpoint", "trav.run", ["stages=[predict]", *_drive(), "predict.checkpoint={d}/empty.ckpt"],
     "empty.ckpt: not a trav checkpoint"),
    ("text checkpoint", "trav.run", ["stages=[predict]", *_drive(), "predict.checkpoint={d}/text.ckpt"],
     "text.ckpt: not a trav checkpoint"),
    ("truncated checkpoint", "trav.run", ["stages=[predict]", *_drive(), "predict.checkpoint={d}/trunc.ckpt"],
     "trunc.ckpt: not a trav checkpoint"),
    ("another project's checkpoint", "trav.run", ["stages=[predict]", *_drive(), "predict.checkpoint={d}/other.ckpt"],
     "other.ckpt: not a trav checkpoint"),
    ("another model", "trav.run", ["stages=[map]", *_drive(), "map.checkpoint={d}/renamed.ckpt"],
     "renamed.ckpt: its model config 'gone_net' is not one this trav version builds"),
    ("wrong weight shapes", "trav.run", ["stages=[predict]", *_drive(), "predict.checkpoint={d}/resized.ckpt"],
     "resized.ckpt: weights do not fit model 'dual_stream'"),
    ("no image size", "trav.run", ["stages=[predict]", *_drive(), "predict.checkpoint={d}/nosize.ckpt"],
     "nosize.ckpt: records no training image size"),
    ("eval record without threshold", "trav.run", ["stages=[map]", *_drive(), "map.checkpoint={d}/noeval.ckpt"],
     "noeval.ckpt: its trav_eval record has no numeric threshold"),
    ("grid resolution 0", "trav.run", ["stages=[map]", *_drive(), "map.semantic=false", "map.grid.resolution=0"],
     "map.grid.resolution: must be > 0"),
    ("grid too large", "trav.run", ["stages=[map]", *_drive(), "map.semantic=false", "map.grid.size=100000"],
     "map.grid: a 100000 m grid at 0.1 m is 1000000x1000000 cells and would take"),
    ("16-bit prediction PNGs", "trav.run", ["stages=[map]", *_drive(), "map.predictions={d}/p16"],
     "0000.png: prediction PNG is single-channel uint16"),
    ("no prediction PNG, no checkpoint", "trav.run", ["stages=[map]", *_drive(), "map.predictions={d}/out_dir"],
     "no prediction there and no checkpoint"),
    ("duplicate frame id", "trav.run", ["stages=[map]", *_drive("dup"), "map.semantic=false"],
     "frames.txt: line 2: frame id 0000 is listed twice"),
    ("unsorted poses", "trav.run", ["stages=[map]", *_drive("back"), "map.semantic=false"],
     "poses.txt: line 4: stamp 0.050000 s goes back"),
    ("export: missing checkpoint", "trav.tools.export", ["{d}/nope.ckpt", "{d}/net.pt"],
     "nope.ckpt: checkpoint not found (it is written by stages=[train] to <run>/checkpoints/last.ckpt); "
     "pass another CHECKPOINT argument"),
    ("export: output is a folder", "trav.tools.export", ["{d}/good.ckpt", "{d}/out_dir"], "out_dir: is a folder"),
    ("export: onnx without the extra", "trav.tools.export", ["{d}/good.ckpt", "{d}/net.onnx", "--format", "onnx"],
     "--format onnx: needs onnx and onnxruntime (onnx is not installed); pip install -e '.[export]'"),
]


#: rows that also run as a real ``python -m`` process (one per entry point, and a data error)
IN_A_PROCESS = {"missing checkpoint", "unsorted poses", "export: missing checkpoint"}


def _argv(files: Path, module: str, args: list[str]) -> list[str]:
    argv = [a.replace("{d}", str(files)) for a in args]
    if module == "trav.run":
        argv += [f"hydra.run.dir={files}/runs/{abs(hash(tuple(argv)))}"]
    return argv


def _check(returncode: int, stderr: str, names: str) -> None:
    lines = [ln for ln in stderr.splitlines() if ln.startswith("trav: error:")]
    assert returncode == 1, (returncode, stderr[-3000:])
    assert "Traceback" not in stderr, stderr[-3000:]
    assert len(lines) == 1, stderr[-3000:]
    assert names in lines[0], lines[0]


@pytest.fixture
def quiet_env(monkeypatch):
    """No full-error switch; the root logger as it was (Hydra's job logging adds handlers)."""
    # set, not deleted: cli() sets HYDRA_FULL_ERROR=1 for Hydra, and monkeypatch restores only
    # what it set (a later test in this process would otherwise see full errors switched on)
    for k in ("HYDRA_FULL_ERROR", "TRAV_FULL_ERROR", "TRAV_USER_HYDRA_FULL_ERROR"):
        monkeypatch.setenv(k, "0")
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level
    yield monkeypatch
    root.handlers[:] = handlers
    root.setLevel(level)


@pytest.mark.parametrize("module, args, names", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_user_error_is_one_line(files: Path, quiet_env, capsys, module: str, args: list[str], names: str):
    argv = _argv(files, module, args)
    if "onnx" in argv:
        quiet_env.setitem(sys.modules, "onnx", None)  # `import onnx` raises ImportError
    if module == "trav.run":
        from trav.run import cli

        quiet_env.setattr(sys, "argv", ["trav.run", *argv])
        with pytest.raises(SystemExit) as e:
            cli(argv)
        code = e.value.code
    else:
        from trav.tools.export import main

        code = main(argv)
    _check(code, capsys.readouterr().err, names)


@pytest.mark.parametrize("module, args, names", [c[1:] for c in CASES if c[0] in IN_A_PROCESS],
                         ids=[c[0] for c in CASES if c[0] in IN_A_PROCESS])
def test_user_error_is_one_line_in_a_process(files: Path, module: str, args: list[str], names: str):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "0"}
    for k in ("TRAV_FULL_ERROR", "TRAV_USER_HYDRA_FULL_ERROR"):
        env.pop(k, None)
    r = subprocess.run([sys.executable, "-m", module, *_argv(files, module, args)], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=300)
    _check(r.returncode, r.stderr, names)
