"""A raw scan's checks word for word (``trav/io.py``): a scan of only no-returns refused by
default with its record count, the kept points float32 whatever the records' dtype, and the
column names' checks (x, y and z required, a known column named twice) naming the setting.
"""

from __future__ import annotations

import numpy as np
import pytest

from trav.errors import TravError
from trav.io import check_lidar_fields, drop_no_returns


def test_a_scan_of_only_no_returns_is_refused_unless_allowed():
    recs = np.array([[0, 0, 0, 5], [np.nan, 1, 1, 1], [np.inf, 0, 0, 0]], np.float32)
    with pytest.raises(TravError) as e:
        drop_no_returns(recs, "drive/lidar/000001.bin")
    assert str(e.value) == ("drive/lidar/000001.bin: scan has no valid points (3 records, all empty, "
                            "zero or NaN no-returns)")
    pts, keep = drop_no_returns(recs, "x.bin", allow_empty=True)
    assert pts.shape == (0, 4) and keep.tolist() == [False, False, False]


def test_the_kept_points_are_float32_whatever_the_records_dtype():
    recs = np.array([[1.0, 2.0, 3.0, np.nan], [0, 0, 0, 1], [4.0, 5.0, 6.0, 7.0]], np.float64)
    pts, keep = drop_no_returns(recs, "x.bin")
    assert pts.dtype == np.float32 and pts.flags.c_contiguous
    assert pts.tolist() == [[1, 2, 3, 0], [4, 5, 6, 7]] and keep.tolist() == [True, False, True]


def test_the_column_names_checks_name_the_setting():
    with pytest.raises(TravError) as e:
        check_lidar_fields(["x", "y", "intensity"])
    assert str(e.value) == ("lidar_fields: the scan's columns ['x', 'y', 'intensity'] lack ['z']; "
                            "name the columns of each float32 record in file order")
    with pytest.raises(TravError) as e:
        check_lidar_fields(["x", "y", "z", "y", "ring", "ring"], where="calib.yaml: lidar_fields")
    assert str(e.value) == "calib.yaml: lidar_fields: column 'y' is named twice in ['x', 'y', 'z', 'y', 'ring', 'ring']"
    # unknown columns may repeat (each is read past)
    assert check_lidar_fields(["x", "y", "z", "pad", "pad"]) == ("x", "y", "z", "pad", "pad")


# -- a scan file's size and columns --------------------------------------------------------------

def ring_scan(n: int, cols: int, seed: int = 0) -> np.ndarray:
    """(n, cols) float32 records of a spinning LiDAR's ring (consecutive points ~2 cm apart),
    every 10th a NaN no-return and every 15th an all-zero one, extra columns a ring index."""
    rng = np.random.default_rng(seed)
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 10.0 + 0.01 * rng.standard_normal(n)
    rec = np.zeros((n, cols), np.float32)
    rec[:, 0], rec[:, 1], rec[:, 2] = r * np.cos(a), r * np.sin(a), -1.5
    rec[:, 3] = rng.uniform(0, 100, n)
    rec[:, 4:] = 7.0
    rec[::10, :3] = np.nan
    rec[::15, :3] = 0.0
    return rec


def test_a_five_column_scan_read_as_four_is_named_and_a_four_column_one_is_read(tmp_path):
    from trav.io import read_scan_raw

    p = tmp_path / "five.bin"
    ring_scan(4000, 5).tofile(p)  # 80,000 bytes: whole 16-byte and 20-byte records alike
    with pytest.raises(TravError) as e:
        read_scan_raw(p)
    assert str(e.value) == (f"{p}: the file reads as 5 float32 columns per point, not 4 (x, y, z, "
                            "intensity): set lidar_fields in the sequence's calib.yaml to its columns "
                            "in order, e.g. [x, y, z, intensity, ring]")
    out = read_scan_raw(p, fields=["x", "y", "z", "intensity", "ring"])
    assert out.dtype == np.float32 and out.shape == (4000, 4)
    np.testing.assert_array_equal(out, ring_scan(4000, 5)[:, :4])
    p4 = tmp_path / "four.bin"
    ring_scan(5000, 4).tofile(p4)  # 80,000 bytes too, a real 4-column scan
    np.testing.assert_array_equal(read_scan_raw(p4), ring_scan(5000, 4))


def test_a_size_that_fits_no_record_names_the_columns(tmp_path):
    from trav.io import read_scan_raw

    p = tmp_path / "cut.bin"
    p.write_bytes(b"\0" * 42)
    with pytest.raises(TravError) as e:
        read_scan_raw(p, fields=["x", "y", "z", "intensity", "ring"])
    assert str(e.value) == (f"{p}: size 42 bytes is not a whole number of 20-byte records (x, y, z, "
                            "intensity, ring: float32 each); the file is truncated, or its columns are "
                            "other than these: set lidar_fields in the sequence's calib.yaml (e.g. "
                            "[x, y, z, intensity, ring])")


# -- images and label images ---------------------------------------------------------------------

def test_a_one_pixel_png_is_complete_and_a_colour_label_image_is_refused(tmp_path):
    import cv2

    from trav.io import read_mask

    p = tmp_path / "one.png"
    cv2.imwrite(str(p), np.full((1, 1), 3, np.uint8))
    assert p.stat().st_size < 80  # IEND within the first 64 bytes of the tail
    assert read_mask(p).tolist() == [[3]]
    c = tmp_path / "colour.png"
    cv2.imwrite(str(c), np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(TravError) as e:
        read_mask(c)
    assert str(e.value) == f"{c}: label image has 3 channels; expected a single-channel id image"
    with pytest.raises(TravError) as e:
        read_mask(tmp_path / "none.png")
    assert str(e.value) == f"{tmp_path / 'none.png'}: label image not found"


def test_an_unreadable_image_file_is_named_with_the_os_reason(tmp_path, monkeypatch):
    from pathlib import Path

    from trav.io import read_mask

    p = tmp_path / "locked.png"
    p.write_bytes(b"\x89PNG")

    def denied(self):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "read_bytes", denied)
    with pytest.raises(TravError) as e:
        read_mask(p)
    assert str(e.value) == f"{p}: cannot read label image (Permission denied)"


# -- atomic writes -------------------------------------------------------------------------------

def test_an_atomic_write_makes_missing_folders_and_gives_the_umasks_mode(tmp_path):
    import os

    from trav.io import atomic_write_bytes

    old = os.umask(0o022)
    try:
        p = tmp_path / "a" / "b" / "c.bin"
        atomic_write_bytes(p, b"xyz")
    finally:
        os.umask(old)
    assert p.read_bytes() == b"xyz" and (p.stat().st_mode & 0o777) == 0o644


# -- the column-count heuristic's limits ---------------------------------------------------------

def judged(tmp_path, rec: np.ndarray) -> bool:
    """Whether read_scan_raw (default 4 columns) calls the file a 5-column scan."""
    from trav.io import read_scan_raw

    p = tmp_path / "scan.bin"
    rec.astype(np.float32).tofile(p)
    try:
        read_scan_raw(p)
    except TravError as e:
        assert "reads as 5 float32 columns" in str(e)
        return True
    return False


def test_the_heuristic_judges_scans_of_200_records_and_more_only(tmp_path):
    # 800 values: 160 five-column records (200 as four columns), the shortest it judges
    assert judged(tmp_path, ring_scan(160, 5))
    assert not judged(tmp_path, ring_scan(80, 5))  # 400 values: too few to tell, read as 4


def test_the_heuristic_needs_50_usable_records_and_ignores_zero_records(tmp_path):
    # 2,000 five-column records (10,000 values: all within the 10,080 it looks at), exactly 50
    # of them usable (consecutive ring points), the rest NaN no-returns
    full = ring_scan(2000, 5)
    usable = np.flatnonzero(np.isfinite(full[:, :3]).all(1) & (full[:, :3] != 0).any(1))[:50]
    rec = full.copy()
    rec[:, :3] = np.nan
    rec[usable, :3] = full[usable, :3]
    assert judged(tmp_path, rec)
    # every other record all zeros (no-returns a driver writes as 0, 0, 0): left out, still told apart
    rec = ring_scan(2000, 5)
    rec[1::2, :3] = 0.0
    assert judged(tmp_path, rec)
