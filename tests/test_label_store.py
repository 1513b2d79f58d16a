"""The label store and the label stage: atomic, resumable, shardable."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.synthetic_tiny import TINY_OVERRIDES
from trav.labelers.base import LabelResult
from trav.labelers.store import LabelStore, config_hash
from trav.stages.label import shard_frames


def _result(h=4, w=5) -> LabelResult:
    return LabelResult(np.ones((h, w), np.uint8), np.array([[1.0, 2.0]]), np.array([1]),
                       {"chosen": np.array(2), "candidates": np.zeros((3, 200, 200), bool)})


def test_save_load_status_skip_manifest(tmp_path: Path):
    store = LabelStore(tmp_path / "s")
    assert store.status("a") is None
    store.save("a", _result())
    store.skip("b", "no future motion")
    assert store.status("a") == "ok" and store.status("b") == "skipped"
    r = store.load("a")
    assert r.dense.shape == (4, 5) and r.sparse_labels.tolist() == [1]
    assert int(r.debug["chosen"]) == 2 and "candidates" not in r.debug  # big arrays stay out
    m = store.write_manifest()
    assert m["labelled"] == 1 and m["skipped"] == {"b": "no future motion"}
    assert m["skip_reasons"] == {"no future motion": 1}
    assert not list((tmp_path / "s").rglob("*.tmp"))
    with pytest.raises(FileNotFoundError, match="stages=\\[label\\]"):
        store.load("zz")


def test_config_hash_is_order_free_and_sensitive():
    assert config_hash({"a": 1, "b": 2}) == config_hash({"b": 2, "a": 1})
    assert config_hash({"a": 1}) != config_hash({"a": 2})


def test_shards_partition_the_frames():
    keys = [(k, i) for k in range(3) for i in range(7)]
    parts = [shard_frames(keys, s, 4) for s in range(4)]
    assert sorted(x for p in parts for x in p) == sorted(keys)
    assert all(len(p) in (5, 6) for p in parts)
    assert parts == [shard_frames(keys, s, 4) for s in range(4)]  # deterministic
    with pytest.raises(ValueError, match="label.shard"):
        shard_frames(keys, 4, 4)


def _label_cmd(tmp_path: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "trav.run", "stages=[label]", "labeler=evaa", *TINY_OVERRIDES,
            "dataset.frames_per_sequence=8", f"dataset.root={tmp_path / 'world'}",
            f"paths.labels_dir={tmp_path / 'labels'}", "label.figures=0", *extra]


def test_killed_run_resumes_with_nothing_lost(tmp_path: Path):
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    # first a complete run in another store folder generates the world (so the timed run only labels)
    subprocess.run(_label_cmd(tmp_path, "label.split=test", f"hydra.run.dir={tmp_path / 'r0'}"),
                   env=env, check=True, capture_output=True, timeout=600)
    proc = subprocess.Popen(_label_cmd(tmp_path, f"hydra.run.dir={tmp_path / 'r1'}"), env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # the test frames of r0 are in the store already; kill r1 once its first train frame lands
    (frames_dir,) = (tmp_path / "labels").glob("*/frames")
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not list(frames_dir.glob("offroad_00_*.npz")):
        time.sleep(0.02)
    killed = proc.poll() is None
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    done_before = sorted(p.name for p in frames_dir.glob("offroad_00_*.npz"))
    assert killed and 0 < len(done_before) < 8, "the run finished before it could be killed"
    # a write the kill cut short leaves a .tmp; the store removes those older than 10 min only
    # (a younger one may be another shard's write in flight), so age them as a later run sees them
    for t in frames_dir.parent.rglob("*.tmp"):
        os.utime(t, (time.time() - 700, time.time() - 700))
    r = subprocess.run(_label_cmd(tmp_path, f"hydra.run.dir={tmp_path / 'r2'}"), env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    import json

    metrics = json.loads((tmp_path / "r2" / "metrics.json").read_text())
    store = LabelStore(frames_dir.parent)
    assert metrics["label/frames_labelled"] + metrics["label/frames_skipped"] == 8
    assert metrics["label/new_this_run"] + metrics["label/frames_skipped"] == 8 - len(done_before)
    for key in store.labelled():  # every file is whole
        store.load(key)
    assert not list(frames_dir.parent.rglob("*.tmp"))


def test_a_moved_dataset_gets_a_new_store_and_says_so(tmp_path: Path, caplog):
    labels = tmp_path / "labels"
    ds = {"name": "folder", "root": "/data/drive", "max_pose_gap_s": 2.0}
    lab = {"name": "footprint", "tau": 80}
    with caplog.at_level("INFO", logger="trav.labelers.store"):
        old = LabelStore.for_config(labels, ds, lab)
    assert "is new: no labels made with these settings yet" in caplog.text
    for k in ("a", "b"):
        old.save(k, _result())
    LabelStore.for_config(labels, {**ds, "max_pose_gap_s": 5.0}, lab)  # another setting: no hint
    caplog.clear()
    with caplog.at_level("INFO", logger="trav.labelers.store"):
        LabelStore.for_config(labels, ds, lab)  # the same store again: nothing is new
        assert caplog.text == ""
        moved = LabelStore.for_config(labels, {**ds, "root": "/mnt/usb/drive"}, lab)
    warn = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warn) == 1 and moved.root != old.root
    assert f"{old.root.name} holds 2 labels of the same drive and labeler at dataset.root=/data/drive" in warn[0]
    caplog.clear()
    with caplog.at_level("INFO", logger="trav.labelers.store"):  # another labeler: not the same store moved
        LabelStore.for_config(labels, {**ds, "root": "/elsewhere"}, {**lab, "tau": 70})
    assert not [r for r in caplog.records if r.levelname == "WARNING"]
