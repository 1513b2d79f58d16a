"""A label store that never reports a wrong "ok" (issue 11, items 6-8): labels keyed on their
inputs, corrupt files relabelled, one bad frame recorded and skipped, a manifest kept true."""

from __future__ import annotations

import json
import os
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from trav.io import atomic_write_bytes
from trav.labelers.base import LabelResult
from trav.labelers.store import LabelStore
from trav.run import CONF_DIR, run
from trav.stages.context import RunContext
from trav.stages.label import label_store


def _cfg(root: Path, labels: Path, *extra: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=[
            "dataset=folder", f"dataset.root={root}", "stages=[label]", "labeler=footprint",
            f"paths.labels_dir={labels}", "label.figures=0", *extra])


def _label(root: Path, tmp: Path, name: str, *extra: str) -> dict:
    return run(_cfg(root, tmp / "labels", *extra), tmp / name)


def _store(tmp: Path) -> LabelStore:
    (d,) = (tmp / "labels").iterdir()
    return LabelStore(d)


def _result() -> LabelResult:
    return LabelResult(np.ones((4, 5), np.uint8), np.array([[1.0, 2.0]]), np.array([1]), {})


# ---- item 6: stale labels -------------------------------------------------------------------

def test_edited_poses_or_replaced_scan_relabel(folder_drive: Path, tmp_path: Path):
    m = _label(folder_drive, tmp_path, "r0")
    assert m["label/new_this_run"] == 5
    assert _label(folder_drive, tmp_path, "r1")["label/new_this_run"] == 0  # nothing changed
    # a re-run SLAM writes a new poses.txt (same size, new content): every frame is stale
    p = folder_drive / "s0" / "poses.txt"
    rows = np.loadtxt(p)
    rows[:, 2] += 0.05
    np.savetxt(p, rows, fmt="%.6f")
    os.utime(p, ns=(time.time_ns() + 10**9, time.time_ns() + 10**9))
    assert _label(folder_drive, tmp_path, "r2")["label/new_this_run"] == 5
    # one scan replaced (same size, new content): only its frame is relabelled
    scan = folder_drive / "s0" / "lidar" / "0001.bin"
    pts = np.fromfile(scan, "<f4").reshape(-1, 4)
    pts[:, :2] *= 1.01
    pts.astype("<f4").tofile(scan)
    os.utime(scan, ns=(time.time_ns() + 2 * 10**9, time.time_ns() + 2 * 10**9))
    assert _label(folder_drive, tmp_path, "r3")["label/new_this_run"] == 1
    assert len(list((tmp_path / "labels").iterdir())) == 1  # one store, not one per edit


def test_store_key_ignores_settings_that_do_not_change_labels(tmp_path: Path):
    def root(*extra):
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(config_name="config", overrides=[f"paths.labels_dir={tmp_path}", *extra])
        return label_store(RunContext(cfg, tmp_path / "out")).root

    base = root()
    assert root("dataset.workers=7", "dataset.progress=false") == base
    assert root("dataset.seed=3") != base  # a different world: different labels


# ---- item 7: corrupt or partial label files ---------------------------------------------------

def test_corrupt_label_is_relabelled_and_load_names_the_path(folder_drive: Path, tmp_path: Path):
    _label(folder_drive, tmp_path, "r0")
    store = _store(tmp_path)
    bad = store.frame_path("s0_0002")
    bad.write_bytes(bad.read_bytes()[:40])  # a partial file (a full disk, a killed copy)
    assert store.status("s0_0002") is None
    with pytest.raises(Exception, match=str(bad)):
        store.load("s0_0002")
    m = _label(folder_drive, tmp_path, "r1")
    assert m["label/new_this_run"] == 1 and m["label/frames_labelled"] == 5
    assert zipfile.ZipFile(bad).testzip() is None
    # an npz without the label arrays is not a label either
    buf = __import__("io").BytesIO()
    np.savez(buf, other=np.zeros(3))
    atomic_write_bytes(store.frame_path("s0_0001"), buf.getvalue())
    assert store.status("s0_0001") is None


def test_a_frame_that_now_skips_loses_its_old_label(tmp_path: Path):
    store = LabelStore(tmp_path / "s")
    store.save("a", _result())
    store.skip("a", "no pose")
    assert store.status("a") == "skipped" and not store.frame_path("a").exists()
    assert store.labelled() == []


def test_stale_tmp_files_are_cleaned(tmp_path: Path):
    store = LabelStore(tmp_path / "s")
    old = store.root / "frames" / ".a.npz.x1.tmp"
    fresh = store.root / "frames" / ".b.npz.x2.tmp"  # maybe another shard's write in flight
    old.write_bytes(b"half")
    fresh.write_bytes(b"half")
    t = time.time() - 3600
    os.utime(old, (t, t))
    LabelStore(tmp_path / "s")
    assert not old.exists() and fresh.exists()


@pytest.mark.parametrize("umask", [0o022, 0o002])
def test_files_follow_the_umask(tmp_path: Path, umask: int):
    prev = os.umask(umask)
    try:
        store = LabelStore(tmp_path / "s")
        store.save("a", _result())
        store.skip("b", "no pose")
    finally:
        os.umask(prev)
    for p in (store.frame_path("a"), store.skip_path("b")):
        assert p.stat().st_mode & 0o777 == 0o666 & ~umask


def test_writes_are_fsynced_before_the_rename(tmp_path: Path, monkeypatch):
    import trav.io as tio

    events: list[str] = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(tio.os, "fsync", lambda fd: (events.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(tio.os, "replace", lambda a, b: (events.append("replace"), real_replace(a, b))[1])
    tio.atomic_write_bytes(tmp_path / "x.bin", b"abc")
    assert events[:2] == ["fsync", "replace"] and (tmp_path / "x.bin").read_bytes() == b"abc"


# ---- item 8: one bad frame must not stop a run -----------------------------------------------

def test_bad_frames_become_recorded_skips(folder_drive: Path, tmp_path: Path):
    scan = folder_drive / "s0" / "lidar" / "0002.bin"
    scan.write_bytes(scan.read_bytes()[:-5])  # truncated
    (folder_drive / "s0" / "images" / "0003.png").write_bytes(b"not a png")
    m = _label(folder_drive, tmp_path, "r0")
    assert m["label/frames_labelled"] == 3 and m["label/frames_skipped"] == 2
    assert m["label/frames_data_error"] == 2
    manifest = json.loads((_store(tmp_path).root / "manifest.json").read_text())
    assert "0002.bin" in manifest["skipped"]["s0_0002"] and "data error" in manifest["skipped"]["s0_0002"]
    assert "0003.png" in manifest["skipped"]["s0_0003"]
    assert manifest["skip_reasons"]["data error"] == 2
    # fixed data are picked up on the next run (the fingerprint changed)
    scan.write_bytes(np.zeros((0, 4), "<f4").tobytes() + (folder_drive / "s0" / "lidar" / "0001.bin").read_bytes())
    assert _label(folder_drive, tmp_path, "r1")["label/new_this_run"] == 1


def test_manifest_is_rewritten_during_the_run(folder_drive: Path, tmp_path: Path, monkeypatch):
    import trav.stages.label as stage

    seen: list[int] = []
    real_build = stage.build_labeler

    def build(ctx):
        inner = real_build(ctx)

        class Spy:
            def label(self, seq, frame):
                mf = next((tmp_path / "labels").glob("*/manifest.json"), None)
                seen.append(json.loads(mf.read_text())["labelled"] if mf else -1)
                if frame.index == 4:
                    raise RuntimeError("killed")  # the run dies here; the manifest must be true
                return inner.label(seq, frame)

        return Spy()

    monkeypatch.setattr(stage, "build_labeler", build)
    with pytest.raises(RuntimeError, match="killed"):
        _label(folder_drive, tmp_path, "r0", "label.manifest_every=2")
    assert seen[4] >= 2  # frames 0-3 done; the manifest on disk was written after frame 1 or 3
    manifest = json.loads(next((tmp_path / "labels").glob("*/manifest.json")).read_text())
    assert manifest["labelled"] == 4


def test_training_leaves_out_stale_and_corrupt_labels(folder_drive: Path, tmp_path: Path):
    from trav.datasets.datamodule import LabelledFrames
    from trav.datasets.folder import FolderDataset

    _label(folder_drive, tmp_path, "r0")
    store = _store(tmp_path)
    store.frame_path("s0_0001").write_bytes(b"PK\x03\x04 broken")
    scan = folder_drive / "s0" / "lidar" / "0002.bin"
    os.utime(scan, ns=(time.time_ns() + 10**9, time.time_ns() + 10**9))  # replaced since labelling
    seqs = FolderDataset(root=str(folder_drive), sequences=["s0"]).sequences()
    ds = LabelledFrames(seqs, store, image_size=(32, 24), mean=(0.5,) * 3, std=(0.25,) * 3)
    assert [seqs[0].key(i) for _, i in ds.index] == ["s0_0000", "s0_0003", "s0_0004"]
