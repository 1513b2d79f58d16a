"""The command line as a person uses it: no torch for help/config/errors, one-line errors,
the threads setting, smoke runs marked as such."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from trav.errors import ConfigError
from trav.run import CONF_DIR, check_added_keys, run
from trav.threads import apply_threads, processes_sharing, resolve_threads

ROOT = Path(__file__).resolve().parents[1]

# runs a module as `python -m` would, then reports whether torch got imported
PROBE = """
import runpy, sys
sys.argv = [sys.argv[1], *sys.argv[2:]]
try:
    runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
    code = 0
except SystemExit as e:
    code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
sys.stderr.write("\\nTORCH_IMPORTED=%s\\n" % ("torch" in sys.modules))
sys.exit(code)
"""


def _probe(module: str, *args: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if k not in ("HYDRA_FULL_ERROR", "TRAV_USER_HYDRA_FULL_ERROR")}
    env = {**base, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.run([sys.executable, "-c", PROBE, module, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def _torch_imported(r: subprocess.CompletedProcess) -> bool:
    assert "TORCH_IMPORTED=" in r.stderr, r.stderr[-2000:]
    return "TORCH_IMPORTED=True" in r.stderr


def test_help_cfg_and_config_errors_import_no_torch(tmp_path: Path):
    r = _probe("trav.run", "--help", cwd=tmp_path)
    assert r.returncode == 0 and "== Config groups" in r.stdout and not _torch_imported(r)
    r = _probe("trav.run", "--cfg", "job", "--resolve", "dataset=folder", "dataset.root=/nowhere", cwd=tmp_path)
    assert r.returncode == 0 and "root: /nowhere" in r.stdout and "${" not in r.stdout
    assert not _torch_imported(r)
    # an unknown key: one line naming the closest valid key, no traceback, no torch
    r = _probe("trav.run", "train.epoch=3", cwd=tmp_path)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith("TORCH_IMPORTED")]
    assert r.returncode == 1 and len(lines) == 1, r.stderr
    assert lines[0].startswith("trav: error: train.epoch: no such setting (did you mean train.")
    assert "HYDRA_FULL_ERROR=1" in lines[0] and not _torch_imported(r)
    r = _probe("trav.run", "dataset=folde", cwd=tmp_path)
    assert r.returncode == 1 and "dataset=folde: no such option (did you mean folder?)" in r.stderr
    assert not _torch_imported(r)
    # --cfg job refuses a '+key' that a run refuses (it never reaches the run's check)
    r = _probe("trav.run", "--cfg", "job", "+train.epoch=3", cwd=tmp_path)
    assert r.returncode == 1 and "trav: error: +train.epoch=3: train.epoch is not a trav setting" in r.stderr
    assert "train:" not in r.stdout and not _torch_imported(r)
    r = _probe("trav.run", "--cfg", "job", "+trainer.limit_train_batches=2", cwd=tmp_path)
    assert r.returncode == 0 and "limit_train_batches: 2" in r.stdout


def test_tables_and_import_bag_clis_import_no_torch(tmp_path: Path):
    r = _probe("experiments.tables", str(tmp_path), cwd=tmp_path)
    assert r.returncode != 0 and not _torch_imported(r)
    r = _probe("trav.tools.import_bag", "--help", cwd=tmp_path)
    assert r.returncode == 0 and "--camera-info-topic" in r.stdout and not _torch_imported(r)


def test_data_error_is_one_line_and_full_error_shows_traceback(tmp_path: Path):
    args = ("dataset=folder", f"dataset.root={tmp_path / 'nowhere'}", "stages=[inspect]", f"hydra.run.dir={tmp_path / 'o'}")
    r = _probe("trav.run", *args, cwd=tmp_path)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    err = [ln for ln in r.stderr.splitlines() if ln.startswith("trav: error:")]
    assert err == [f"trav: error: {tmp_path / 'nowhere'}: dataset root not found (config key dataset.root) "
                   "(HYDRA_FULL_ERROR=1 shows the traceback)"]
    r = _probe("trav.run", *args, cwd=tmp_path, env={"HYDRA_FULL_ERROR": "1"})
    assert r.returncode == 1 and "Traceback" in r.stderr and "DataNotFoundError" in r.stderr


def test_unexpected_exception_keeps_its_traceback(tmp_path: Path):
    # a plugin bug (not a trav error) must not be folded into one line: corrupt a yaml the
    # folder adapter parses with a type error it does not anticipate
    r = _probe("trav.run", "dataset=folder", f"dataset.root={tmp_path}", "stages=[inspect]",
               "dataset.sequences=5", f"hydra.run.dir={tmp_path / 'o'}", cwd=tmp_path)
    assert r.returncode == 1 and "Traceback" in r.stderr and "trav: error:" not in r.stderr


def _compose(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_plus_key_in_trav_settings_is_rejected_with_closest():
    cfg = _compose(["+train.epoch=3"])
    with pytest.raises(ConfigError, match=r"\+train\.epoch=3: train\.epoch is not a trav setting.*did you mean train\."):
        check_added_keys(cfg, ["+train.epoch=3"])
    # third-party nodes and group additions stay open: Lightning's Trainer takes many keys
    cfg = _compose(["+trainer.limit_train_batches=2"])
    check_added_keys(cfg, ["+trainer.limit_train_batches=2", "++seed=3", "+experiment=ours"])


def test_threads_auto_divides_cores_among_processes(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(8)), raising=False)
    assert resolve_threads("auto", user_env=None) == 8
    assert resolve_threads("auto", processes=2, user_env=None) == 4
    assert resolve_threads("auto", processes=4, workers=1, user_env=None) == 1
    assert resolve_threads("auto", processes=16, user_env=None) == 1  # never 0
    assert resolve_threads("auto", user_env="3") == 3  # an exported OMP_NUM_THREADS wins
    assert resolve_threads(5, processes=4, user_env="3") == 5  # an explicit count wins over all
    for bad in (0, "two", 1.5):
        with pytest.raises(ConfigError, match="threads="):
            resolve_threads(bad)
    ddp = {"trainer": {"strategy": "ddp", "devices": 2}}
    assert processes_sharing(ddp) == 2 and processes_sharing(ddp, n_jobs=3) == 6
    assert processes_sharing({"trainer": {"devices": 1}}, n_jobs=-1) == 8


def test_apply_threads_sets_torch_and_children(monkeypatch):
    import torch

    before = torch.get_num_threads()
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    try:
        assert apply_threads(1) == 1 and torch.get_num_threads() == 1
        assert os.environ["OMP_NUM_THREADS"] == "1" and os.environ["MKL_NUM_THREADS"] == "1"
        # the default, auto, with torch already loaded: nothing to choose here (OpenMP has read
        # its policy); the processes trav starts choose for themselves before their torch loads
        assert "OMP_WAIT_POLICY" not in os.environ
        apply_threads(1, "passive")
        assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"  # for the processes trav starts
        monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
        apply_threads(1, "passive")
        assert os.environ["OMP_WAIT_POLICY"] == "ACTIVE"  # the user's own wins
        with pytest.raises(ConfigError, match="omp_wait_policy="):
            apply_threads(1, "spin")
    finally:
        torch.set_num_threads(before)


def test_fast_dev_run_is_one_batch_per_stage_and_marked(folder_drive: Path, tmp_path: Path, caplog):
    cfg = _compose(["dataset=folder", f"dataset.root={folder_drive}", "stages=[inspect,label,train,eval]",
                    "labeler=evaa", "train.batch_size=2", "eval.batch_size=2", "train.image_size=[64,48]",
                    "label.figures=0", "eval.figures=0", "inspect.num_frames=4", f"paths.labels_dir={tmp_path / 'l'}",
                    "trainer.fast_dev_run=true", "train.pretrain_lidar.enabled=false"])
    m = run(cfg, tmp_path / "run")
    assert m["run/fast_dev_run"] == 1.0
    assert m["data/inspected_frames"] == 1  # inspect: one frame
    assert m["label/frames_labelled"] + m["label/frames_skipped"] == 2  # label: one batch of frames
    assert m["eval/frames"] == 2  # eval: one batch, not the whole test split (5 frames)
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["run/fast_dev_run"] == 1.0
    assert any("smoke run" in r.getMessage() for r in caplog.records)


def test_real_run_is_not_marked(folder_drive: Path, tmp_path: Path):
    cfg = _compose(["dataset=folder", f"dataset.root={folder_drive}", "stages=[inspect]", "inspect.num_frames=2",
                    "inspect.contact_sheet=0"])
    m = run(cfg, tmp_path / "run")
    assert "run/fast_dev_run" not in m and m["data/inspected_frames"] == 2


def test_quiet_drops_only_the_noise(caplog):
    import logging
    import warnings

    from trav.quiet import quiet_third_party

    quiet_third_party()
    lg = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    with caplog.at_level(logging.INFO, logger="lightning.pytorch.utilities.rank_zero"):
        lg.info("💡 Tip: ... try installing [litlogger](https://pypi.org/project/litlogger/) ...")
        lg.info("GPU available: False, used: False")
    assert [r.getMessage() for r in caplog.records] == ["GPU available: False, used: False"]
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("default")
        quiet_third_party()  # catch_warnings reset the filters
        warnings.warn("`isinstance(treespec, LeafSpec)` is deprecated, use ...", FutureWarning, stacklevel=1)
        warnings.warn("a real warning", UserWarning, stacklevel=1)
    assert [str(w.message) for w in got] == ["a real warning"]


def test_class_table_marks_classes_with_too_few_pixels():
    from trav.stages.evaluate import format_class_table

    text = format_class_table([("grass", "traversable", 52000, 0.97), ("log", "not", 120, 0.5)], 0.42, 1000)
    rows = {r.split("|")[1].strip(): [c.strip() for c in r.split("|")[1:-1]] for r in text.splitlines()
            if r.startswith("| ") and not r.startswith("| class")}
    assert rows["grass"][2:] == ["52000", "97.0", ""]
    assert rows["log"][2:] == ["120", "50.0", "too few pixels to judge"]


def test_label_figure_is_a_grid_that_says_why(tmp_path: Path):
    import cv2
    import numpy as np

    from trav.data import Calib, Frame
    from trav.labelers.base import LabelResult
    from trav.stages.label_figures import label_figure

    H, W = 48, 64
    img = np.full((H, W, 3), 120, np.uint8)
    masks = np.zeros((3, H, W), bool)
    masks[0, 24:], masks[1, 12:], masks[2, :] = True, True, True
    neg = np.array([[10.0, 14.0], [50.0, 14.0]], np.float32)  # inside candidates 1 and 2 only
    res = LabelResult(masks[0].astype(np.uint8), np.concatenate([neg, [[30.0, 40.0]]]).astype(np.float32),
                      np.array([0, 0, 1], np.uint8),
                      {"candidates": masks, "scores": np.array([0.76, 0.79, 0.5], np.float32), "chosen": np.int64(0)})
    gt = np.zeros((H, W), np.uint8)
    gt[24:] = 1
    frame = Frame(image=img, points=np.zeros((0, 4), np.float32), calib=Calib(np.eye(3), np.eye(4), (W, H)),
                  pose=None, timestamp=0.0, sequence="s", index=0, frame_id="0", gt=gt)
    label_figure(frame, res, tmp_path / "f.png", chosen_because="lowest_negative_activation")
    h, w = cv2.imread(str(tmp_path / "f.png")).shape[:2]
    assert h > w / 3, "a grid, not a strip"  # two rows of 3-4 panels
