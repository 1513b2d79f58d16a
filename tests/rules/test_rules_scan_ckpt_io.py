"""Scan files with other columns, scans of the wrong shape, and checkpoints trained on a GPU.

- ``read_scan(fields=...)`` reads a 5-column (x, y, z, intensity, ring) file as its five
  columns, not as the default four (``trav/io.py``).
- ``write_scan`` refuses an array that is not (N, 4) or a flat array of whole records: an
  (N, 3) array whose size is a multiple of 4 used to be written as garbage records.
- A checkpoint written on a GPU (its storages tagged ``cuda:0``) is read, and gets its eval
  threshold, on a machine without one: every ``torch.load`` of ``trav/deploy/checkpoint.py``
  maps to the CPU. The file is made here by tagging a CPU save as ``cuda:0``, which is what
  ``torch.save`` writes for a tensor on the GPU.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.serialization

from trav.deploy.checkpoint import EVAL_KEY, store_eval_threshold, stored_threshold
from trav.errors import DataError
from trav.io import read_scan, write_scan


def test_read_scan_reads_the_columns_it_is_given(tmp_path):
    # 4 records of 5 columns: 20 floats, a multiple of 4, so a 4-column read would "work"
    rec = np.array([[1, 2, 3, 0.5, 7], [4, 5, 6, 0.25, 8], [7, 8, 9, 0.75, 9], [1, 1, 1, 0.1, 10]],
                   dtype="<f4")
    path = tmp_path / "s.bin"
    path.write_bytes(rec.tobytes())
    pts = read_scan(path, fields=("x", "y", "z", "intensity", "ring"))
    np.testing.assert_array_equal(pts, rec[:, :4])
    four = read_scan(path)  # the default four columns: 5 records of garbage
    assert four.shape == (5, 4)


def test_read_scan_with_five_fields_refuses_a_four_column_file_of_another_size(tmp_path):
    path = tmp_path / "s.bin"
    path.write_bytes(np.ones((3, 4), "<f4").tobytes())  # 12 floats: not whole 5-column records
    with pytest.raises(DataError, match="s.bin"):
        read_scan(path, fields=("x", "y", "z", "intensity", "ring"))


@pytest.mark.parametrize("shape", [(4, 3), (5, 3), (2, 8), (2, 2, 4), (6,)])
def test_write_scan_refuses_anything_but_whole_records(tmp_path, shape):
    path = tmp_path / "s.bin"
    with pytest.raises(ValueError) as e:
        write_scan(path, np.ones(shape, np.float32))
    assert str(e.value) == (f"{path}: write_scan takes (N, 4) points x, y, z, intensity (or a flat "
                            f"array of whole records); got shape {shape}")
    assert not path.exists()


def test_write_scan_writes_whole_records_of_either_form(tmp_path):
    pts = np.arange(12, dtype=np.float64).reshape(3, 4)
    write_scan(tmp_path / "a.bin", pts)
    write_scan(tmp_path / "b.bin", pts.ravel())
    assert (tmp_path / "a.bin").read_bytes() == pts.astype("<f4").tobytes()
    assert (tmp_path / "b.bin").read_bytes() == pts.astype("<f4").tobytes()


def _save_as_if_on_gpu(obj, path, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(torch.serialization, "location_tag", lambda storage: "cuda:0")
        torch.save(obj, str(path))


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_a_gpu_checkpoint_gets_its_threshold_on_a_cpu_machine(tmp_path, monkeypatch):
    path = tmp_path / "net.ckpt"
    _save_as_if_on_gpu({"state_dict": {"w": torch.ones(3)}}, path, monkeypatch)
    with pytest.raises(RuntimeError, match="CUDA"):  # the file really claims the GPU
        torch.load(str(path), weights_only=True)
    written = store_eval_threshold(path, 0.42, f1=0.8, split="val")
    assert written == path  # into the checkpoint, not the sidecar a failed load falls back to
    assert not (tmp_path / "net.ckpt.eval.json").exists()
    ckpt = torch.load(str(path), map_location="cpu", weights_only=True)
    assert ckpt[EVAL_KEY] == {"threshold": 0.42, "f1": 0.8, "split": "val"}
    assert stored_threshold(ckpt, path) == pytest.approx(0.42)


def test_store_eval_threshold_never_runs_pickled_code(tmp_path, monkeypatch):
    """weights_only=True: a checkpoint holding an arbitrary object is not unpickled (the
    threshold goes to the sidecar), whatever torch's default for weights_only is."""
    path = tmp_path / "net.ckpt"
    torch.save({"state_dict": {}, "obj": _Custom()}, str(path))
    monkeypatch.setenv("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD", "1")  # torch's default becomes False
    written = store_eval_threshold(path, 0.3, f1=0.7, split="val")
    assert written == tmp_path / "net.ckpt.eval.json"


class _Custom:
    pass
