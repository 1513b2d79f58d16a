"""The checkpoint's eval record and its errors, exactly (``trav/deploy/checkpoint.py``).

Each expected message is written out here: which file a bad threshold came from (the
checkpoint's own record or the ``<ckpt>.eval.json`` sidecar), what the record held, how long an
exception's first line may be, the bounds a threshold may take (0 and 1 included), that the
sidecar is indented like the store's manifest, and that rebuilding a network neither changes
the caller's config nor ignores the LiDAR backend it asks for.
"""

from __future__ import annotations

import json

import pytest

from tests.test_module import tiny_cfg
from trav.deploy.checkpoint import (
    EVAL_KEY,
    CheckpointError,
    _first_line,
    build_network,
    store_eval_threshold,
    stored_threshold,
)


def test_a_sidecar_without_a_threshold_names_the_sidecar_and_shows_the_record(tmp_path):
    path = tmp_path / "net.ckpt"
    side = tmp_path / "net.ckpt.eval.json"
    rec = {"f1": 0.9, "note": "n" * 100}  # longer than the 80 characters the message shows
    side.write_text(json.dumps(rec))
    with pytest.raises(CheckpointError) as e:
        stored_threshold({}, path)
    assert str(e.value) == (f"{side} has no numeric threshold (got {str(rec)[:80]}); rerun "
                            "stages=[eval] on it, or pass the threshold explicitly")


def test_an_unreadable_sidecar_names_itself_and_the_parser_error(tmp_path):
    path = tmp_path / "net.ckpt"
    side = tmp_path / "net.ckpt.eval.json"
    side.write_text("{not json")
    try:
        json.loads("{not json")
    except ValueError as err:
        first = str(err).splitlines()[0]
    with pytest.raises(CheckpointError) as e:
        stored_threshold({}, path)
    assert str(e.value) == (f"{side}: unreadable eval sidecar ({first}); delete it and "
                            "rerun stages=[eval], or pass the threshold explicitly")


@pytest.mark.parametrize("thr", [0.0, 0.25, 1.0])
def test_a_threshold_from_0_to_1_inclusive_is_kept(tmp_path, thr):
    assert stored_threshold({EVAL_KEY: {"threshold": thr}}, tmp_path / "n.ckpt") == thr


@pytest.mark.parametrize("thr", [-0.1, 1.5, 2.5])
def test_a_threshold_outside_0_1_names_the_checkpoints_record(tmp_path, thr):
    path = tmp_path / "n.ckpt"
    with pytest.raises(CheckpointError) as e:
        stored_threshold({EVAL_KEY: {"threshold": thr}}, path)
    assert str(e.value) == (f"{path}: its {EVAL_KEY} record: threshold {thr} is not a probability "
                            "in [0, 1]; rerun stages=[eval]")


def test_without_a_path_no_sidecar_is_read_even_one_named_after_none(tmp_path, monkeypatch):
    """A checkpoint given as a dict alone has no sidecar: not ``None.eval.json`` in the cwd."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "None.eval.json").write_text(json.dumps({"threshold": 0.3}))
    assert stored_threshold({}, None) is None


def test_first_line_of_an_exception_is_cut_at_160_characters():
    assert _first_line(ValueError("a" * 200 + "\nsecond line")) == "a" * 160
    assert _first_line(ValueError("short\nsecond")) == "short"
    assert _first_line(EOFError()) == ""  # a truncated file's error has no message


def test_the_sidecar_is_indented_like_the_stores_manifest(tmp_path):
    path = tmp_path / "net.ckpt"
    path.write_text("not a checkpoint")  # torch.load refuses it: the record goes beside it
    out = store_eval_threshold(path, 0.4, f1=0.8, split="test")
    assert out == tmp_path / "net.ckpt.eval.json"
    rec = {"threshold": 0.4, "f1": 0.8, "split": "test"}
    assert out.read_text() == json.dumps(rec, indent=2)
    assert path.read_text() == "not a checkpoint"


def test_build_network_leaves_the_callers_config_alone_and_takes_the_backend():
    cfg = tiny_cfg("dual_stream")
    cfg["image_encoder"]["weights"] = "imagenet.pth"  # a path a robot may not have
    cfg["lidar_encoder"]["backend"] = "auto"
    net = build_network(cfg, lidar_backend="dense")
    assert cfg["image_encoder"]["weights"] == "imagenet.pth"  # the copy is deep
    assert cfg["lidar_encoder"]["backend"] == "auto"
    assert net.lidar_encoder.backend == "dense"
    assert build_network(cfg).lidar_encoder.backend == "auto"
