"""The Hydra app: run(cfg) without the CLI, and the CLI itself."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from trav.run import CONF_DIR, format_metrics, run


def compose_cfg(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_inspect_on_folder_drive(folder_drive: Path, tmp_path: Path):
    cfg = compose_cfg(["dataset=folder", f"dataset.root={folder_drive}", "stages=[inspect]",
                       "inspect.num_frames=2", "inspect.contact_sheet=2"])
    out = tmp_path / "run"
    m = run(cfg, out)
    assert m["data/frames"] == 10 and m["data/sequences"] == 2 and m["data/inspected_frames"] == 2
    assert m["data/points_in_view"] > 50
    # per-point box/ground classes vs per-pixel ground: the box points are on "ground" pixels,
    # so agreement is below 1 but well above 0
    assert 0.5 < m["data/lidar_pixel_label_agreement"] < 1.0
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert "gt_contact_sheet.png" in figs and "inspect_s0_0000.png" in figs and len(figs) == 3
    assert json.loads((out / "metrics.json").read_text()) == m
    assert "dataset:" in (out / "config.yaml").read_text()
    assert "data/frames" in format_metrics(m)


def test_inspect_skips_a_bad_frame_and_counts_it(folder_drive: Path, tmp_path: Path):
    """A truncated image is a recorded, counted skip (as labeling does), not the end of the run."""
    img = folder_drive / "s0" / "images" / "0000.png"
    img.write_bytes(img.read_bytes()[:-20])
    cfg = compose_cfg(["dataset=folder", f"dataset.root={folder_drive}", "stages=[inspect]", "inspect.frames=[s0:0,s0:1]",
                       "inspect.contact_sheet=0"])
    out = tmp_path / "run"
    m = run(cfg, out)
    assert m["data/inspected_frames"] == 1 and m["data/skipped_frames"] == 1
    skipped = json.loads((out / "inspect_skipped.json").read_text())
    assert list(skipped) == ["s0_0000"] and "0000.png: PNG is truncated" in skipped["s0_0000"]


def test_explicit_frames_and_errors(folder_drive: Path, tmp_path: Path):
    cfg = compose_cfg(["dataset=folder", f"dataset.root={folder_drive}", "stages=[inspect]", "inspect.frames=[s1:3]",
                       "inspect.contact_sheet=0"])
    m = run(cfg, tmp_path / "a")
    assert m["data/inspected_frames"] == 1
    assert [p.name for p in (tmp_path / "a" / "figures").glob("*.png")] == ["inspect_s1_0003.png"]
    with pytest.raises(ValueError, match="unknown sequence"):
        run(compose_cfg(["dataset=folder", f"dataset.root={folder_drive}", "stages=[inspect]", "inspect.frames=[zz:0]"]), tmp_path / "b")
    with pytest.raises(ValueError, match="unknown stages"):
        run(compose_cfg(["dataset=folder", f"dataset.root={folder_drive}", "stages=[bogus]"]), tmp_path / "c")


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    return subprocess.run([sys.executable, "-m", "trav.run", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def test_cli_help_and_cfg_job(tmp_path: Path):
    r = _cli("--help", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "trav" in r.stdout and "dataset" in r.stdout
    r = _cli("--cfg", "job", "dataset=folder", "dataset.root=/nowhere", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "stages:" in r.stdout and "name: folder" in r.stdout


def test_cli_run_dir(folder_drive: Path, tmp_path: Path):
    out = tmp_path / "out"
    r = _cli("dataset=folder", f"dataset.root={folder_drive}", "stages=[inspect]", "inspect.num_frames=1",
             f"hydra.run.dir={out}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (out / "metrics.json").is_file() and (out / "config.yaml").is_file()
    assert "data/frames" in r.stdout


def test_ddp_ranks_above_zero_only_train(folder_drive: Path, tmp_path: Path, monkeypatch):
    monkeypatch.setenv("LOCAL_RANK", "1")  # what Lightning's DDP launcher sets for rank 1
    cfg = compose_cfg(["dataset=folder", f"dataset.root={folder_drive}", "stages=[inspect]"])
    assert run(cfg, tmp_path / "r1") == {}
    assert not (tmp_path / "r1" / "metrics.json").exists() and not (tmp_path / "r1" / "config.yaml").exists()
