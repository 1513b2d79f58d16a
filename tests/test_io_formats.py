"""trav.io's scan and label formats byte by byte: what another tool writes, trav reads.

The files are written here with plain ``numpy.tofile`` / ``struct`` (not trav's writers), so a
reader that got the byte order, the column count or the no-return rule wrong fails, and trav's
writers are read back by plain numpy for the same reason."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from trav.io import (
    DataError,
    read_point_labels,
    read_scan,
    read_scan_raw,
    write_point_labels,
    write_scan,
)


def test_read_scan_drops_no_returns_and_zeroes_a_nan_intensity(tmp_path):
    rec = [(1.0, 2.0, 3.0, 0.5),             # a return
           (np.nan, np.nan, np.nan, 0.0),    # an organised cloud's no-return
           (0.0, 0.0, 0.0, 0.0),             # a KITTI-style no-return
           (np.inf, 1.0, 1.0, 1.0),          # not finite
           (0.0, 0.0, 4.0, np.nan),          # a return (z only) with a NaN intensity
           (-1.5, 0.25, -0.75, 7.0)]
    path = tmp_path / "000000.bin"
    path.write_bytes(b"".join(struct.pack("<4f", *r) for r in rec))
    pts = read_scan(path)
    assert pts.dtype == np.float32 and pts.flags.c_contiguous
    np.testing.assert_array_equal(pts, np.array([[1, 2, 3, 0.5], [0, 0, 4, 0], [-1.5, 0.25, -0.75, 7]],
                                                np.float32))
    raw = read_scan_raw(path)  # every record, one to one with a per-point label file
    assert raw.shape == (6, 4) and np.isnan(raw[1, :3]).all() and np.isnan(raw[4, 3])


def test_an_all_empty_scan_is_an_error_unless_allowed(tmp_path):
    path = tmp_path / "e.bin"
    np.zeros((3, 4), "<f4").tofile(path)
    with pytest.raises(DataError, match=r"e\.bin: scan has no valid points \(3 records"):
        read_scan(path)
    assert read_scan(path, allow_empty=True).shape == (0, 4)
    with pytest.raises(DataError, match="LiDAR scan not found"):
        read_scan(tmp_path / "missing.bin")


def test_write_scan_is_little_endian_float32_records(tmp_path):
    pts = np.array([[1, 2, 3, 4], [5.5, -6, 7, 0.125]], np.float64)  # float64 in: written as float32
    write_scan(tmp_path / "s.bin", pts)
    data = (tmp_path / "s.bin").read_bytes()
    assert len(data) == 2 * 16
    assert struct.unpack("<8f", data) == (1, 2, 3, 4, 5.5, -6, 7, 0.125)
    np.testing.assert_array_equal(read_scan(tmp_path / "s.bin"), pts.astype(np.float32))
    write_scan(tmp_path / "flat.bin", pts.ravel())  # a flat array of whole records is accepted
    assert (tmp_path / "flat.bin").read_bytes() == data


def test_point_labels_keep_the_lower_16_bits_and_check_the_count(tmp_path):
    path = tmp_path / "l.label"
    # SemanticKITTI: upper 16 bits are the instance id
    np.array([3, (7 << 16) | 4, 0xFFFF, 65536 + 1], "<u4").tofile(path)
    lab = read_point_labels(path)
    assert lab.dtype == np.int32
    np.testing.assert_array_equal(lab, [3, 4, 65535, 1])
    assert len(read_point_labels(path, n_points=4)) == 4
    with pytest.raises(DataError, match=r"l\.label: 4 labels for a scan of 5 points"):
        read_point_labels(path, n_points=5)
    (tmp_path / "odd.label").write_bytes(b"\x01\x00\x00\x00\x02")
    with pytest.raises(DataError, match=r"odd\.label: size 5 bytes is not a multiple of 4"):
        read_point_labels(tmp_path / "odd.label")
    with pytest.raises(DataError, match="point label file not found"):
        read_point_labels(tmp_path / "none.label")


def test_write_point_labels_is_uint32_little_endian(tmp_path):
    write_point_labels(tmp_path / "w.label", np.array([1, 300, 70000], np.int64))
    assert struct.unpack("<3I", (tmp_path / "w.label").read_bytes()) == (1, 300, 70000)
    np.testing.assert_array_equal(read_point_labels(tmp_path / "w.label"), [1, 300, 70000 & 0xFFFF])
