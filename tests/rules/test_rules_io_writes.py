"""trav's PNG writer and the cleanup of killed writes, exactly (``trav/io.py``).

- ``write_png`` refuses what OpenCV would write wrong without a word (a float or int32 array is
  cast to 8 bits: probabilities in [0, 1] became a black image) or fail on with a C++
  assertion, and names the path in every error, with the OS's reason for a failed write.
- ``remove_stale_tmp`` removes the ``.*.tmp`` files strictly older than its limit (600 s by
  default: a younger one may be another shard's write in flight) and counts what it removed.
"""

from __future__ import annotations

import os
import time

import cv2
import numpy as np
import pytest

import trav.io
from trav.errors import DataError
from trav.io import remove_stale_tmp, write_png


@pytest.mark.parametrize("array, rgb, got", [
    (np.full((4, 4), 0.5), False, "float64 (4, 4)"),
    (np.ones((4, 4), np.int32), False, "int32 (4, 4)"),
    (np.ones((4, 4), bool), False, "bool (4, 4)"),
    (np.ones((4, 4, 2), np.uint8), False, "uint8 (4, 4, 2)"),
    (np.ones((4, 4, 5), np.uint8), False, "uint8 (4, 4, 5)"),
    (np.ones((0, 4), np.uint8), False, "uint8 (0, 4)"),
    (np.ones((2, 4, 4, 3), np.uint8), False, "uint8 (2, 4, 4, 3)"),
])
def test_write_png_refuses_arrays_opencv_would_write_wrong(tmp_path, array, rgb, got):
    path = tmp_path / "p.png"
    with pytest.raises(ValueError) as e:
        write_png(path, array, rgb=rgb)
    assert str(e.value) == (f"{path}: write_png takes a non-empty uint8 or uint16 (H, W), (H, W, 3) "
                            f"or (H, W, 4) array; got {got}")
    assert not path.exists()


@pytest.mark.parametrize("shape", [(4, 4), (4, 4, 4), (4, 4, 1)])
def test_write_png_with_rgb_takes_three_channels_only(tmp_path, shape):
    path = tmp_path / "p.png"
    with pytest.raises(ValueError) as e:
        write_png(path, np.ones(shape, np.uint8), rgb=True)
    assert str(e.value) == (f"{path}: write_png takes a non-empty uint8 or uint16 (H, W, 3) RGB "
                            f"array; got uint8 {shape}")


@pytest.mark.parametrize("array, rgb", [
    (np.arange(12, dtype=np.uint8).reshape(3, 4), False),
    (np.arange(12, dtype=np.uint16).reshape(3, 4) * 5000, False),
    (np.arange(36, dtype=np.uint8).reshape(3, 4, 3), True),
    (np.arange(36, dtype=np.uint8).reshape(3, 4, 3), False),  # BGR, written as it is
    (np.arange(48, dtype=np.uint8).reshape(3, 4, 4), False),
])
def test_write_png_round_trips_what_it_takes(tmp_path, array, rgb):
    path = tmp_path / "p.png"
    write_png(path, array, rgb=rgb)
    back = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(back[..., ::-1] if rgb else back, array)
    assert back.dtype == array.dtype


def test_write_png_names_the_path_when_encoding_fails(tmp_path, monkeypatch):
    monkeypatch.setattr(trav.io.cv2, "imencode", lambda ext, arr: (False, None))
    path = tmp_path / "p.png"
    with pytest.raises(DataError) as e:
        write_png(path, np.zeros((2, 2), np.uint8))
    assert str(e.value) == f"{path}: could not encode PNG"


def test_write_png_gives_the_os_reason_when_the_write_fails(tmp_path):
    (tmp_path / "file").write_text("x")
    path = tmp_path / "file" / "p.png"  # a file where the folder should be
    with pytest.raises(DataError) as e:
        write_png(path, np.zeros((2, 2), np.uint8))
    assert str(e.value) == f"{path}: cannot write PNG (File exists); free space or clear the path"


def _tmp_file(folder, name, mtime):
    p = folder / name
    p.write_bytes(b"partial")
    os.utime(p, ns=(int(mtime * 1e9), int(mtime * 1e9)))
    return p


def test_remove_stale_tmp_removes_and_counts_the_old_ones_only(tmp_path, monkeypatch):
    now = 1_000_000.0
    monkeypatch.setattr(time, "time", lambda: now)
    old = [_tmp_file(tmp_path, f".a{i}.png.x.tmp", now - 600.5 - i) for i in range(3)]
    young = _tmp_file(tmp_path, ".b.png.x.tmp", now - 599.5)
    edge = _tmp_file(tmp_path, ".c.png.x.tmp", now - 600.0)  # exactly the limit: not older than it
    other = _tmp_file(tmp_path, "d.tmp", now - 5000)  # not a hidden .*.tmp: not ours
    assert remove_stale_tmp(tmp_path) == 3
    assert not any(p.exists() for p in old)
    assert young.exists() and edge.exists() and other.exists()
    assert remove_stale_tmp(tmp_path) == 0
    assert remove_stale_tmp(tmp_path, older_than_s=599.0) == 2  # young and edge
    assert other.exists()


@pytest.mark.skipif(not os.path.isfile("/proc/self/status"), reason="reads Linux's /proc")
def test_current_umask_is_read_without_changing_it(monkeypatch):
    """On Linux the mask comes from /proc: setting and restoring it (the fallback) would change
    it for an instant under every other thread's file creation (a label store's writer pool)."""
    prev = os.umask(0o027)
    try:
        def set_umask(mask):
            raise AssertionError("os.umask called: the mask changed for an instant")
        monkeypatch.setattr(trav.io.os, "umask", set_umask)
        assert trav.io.current_umask() == 0o027
    finally:
        monkeypatch.undo()
        os.umask(prev)


def test_current_umask_falls_back_to_set_and_restore(monkeypatch):
    prev = os.umask(0o027)
    try:
        def unreadable(self, *a, **k):
            raise PermissionError("no /proc here")
        monkeypatch.setattr(trav.io.Path, "read_text", unreadable)
        assert trav.io.current_umask() == 0o027
        assert os.umask(0o027) == 0o027  # restored
    finally:
        monkeypatch.undo()
        os.umask(prev)


def test_atomic_write_goes_through_a_dot_tmp_file_beside_the_target(tmp_path, monkeypatch):
    """The temporary lies in the target's folder (a rename across file systems, /tmp on tmpfs,
    fails with EXDEV) and is named ``.<name>.*.tmp``, the pattern ``remove_stale_tmp`` removes
    after a killed write."""
    seen = []
    real_replace = os.replace
    monkeypatch.setattr(trav.io.os, "replace", lambda a, b: (seen.append((a, b)), real_replace(a, b))[1])
    target = tmp_path / "sub" / "x.bin"
    trav.io.atomic_write_bytes(target, b"abc")
    src, dst = (os.fspath(p) for p in seen[-1])
    assert dst == str(target) and target.read_bytes() == b"abc"
    assert os.path.dirname(src) == str(target.parent)
    name = os.path.basename(src)
    assert name.startswith(".x.bin.") and name.endswith(".tmp") and len(name) > len(".x.bin..tmp")
    assert not os.path.exists(src)
    assert sorted(p.name for p in target.parent.iterdir()) == ["x.bin"]


def test_atomic_write_that_fails_leaves_no_tmp_and_no_target(tmp_path, monkeypatch):
    def full(fd):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(trav.io.os, "fsync", full)
    with pytest.raises(OSError):
        trav.io.atomic_write_bytes(tmp_path / "x.bin", b"abc")
    assert list(tmp_path.iterdir()) == []
