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
    assert p.stat().st_size < 80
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


def test_a_frame_ends_with_its_marker_after_padding_of_any_length(tmp_path):
    import cv2

    from trav.io import read_image

    jpg, png = tmp_path / "a.jpg", tmp_path / "a.png"
    cv2.imwrite(str(jpg), np.full((8, 8, 3), 90, np.uint8))
    cv2.imwrite(str(png), np.full((8, 8, 3), 90, np.uint8))
    whole_jpg, whole_png = jpg.read_bytes(), png.read_bytes()
    # a camera that pads each frame to its 64 KiB buffer: zeros, and whitespace, of any length
    for pad in (b"\x00" * 4095, b"\x00" * 65536, b"\r\n\t " * 1500):
        jpg.write_bytes(whole_jpg + pad)
        assert read_image(jpg).shape == (8, 8, 3)
    # other bytes after the end marker: not a frame that ends there
    for junk in (b"X", b"\xff\xd9X\x00"):
        jpg.write_bytes(whole_jpg + junk)
        with pytest.raises(TravError) as e:
            read_image(jpg)
        assert str(e.value) == (f"{jpg}: JPEG is truncated (no end-of-image marker FFD9 at its end); "
                                "re-copy or re-export the frame")
    # a PNG's IEND is its last chunk: bytes after it (appended metadata) are read past
    for tail in (b"X" * 57, b"tEXt" * 5000, b"\x00" * 4096):
        png.write_bytes(whole_png + tail)
        assert read_image(png).shape == (8, 8, 3)
    png.write_bytes(whole_png[:-1])  # the CRC's last byte cut
    with pytest.raises(TravError) as e:
        read_image(png)
    assert str(e.value) == f"{png}: PNG is truncated (no IEND chunk); re-copy or re-export the frame"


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


def driver_scan(n: int, cols: int, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """:func:`ring_scan` with its extra columns varied (ring, time, reflectivity: uniform 0-64)
    and Gaussian noise of ``noise`` metres on x, y and z."""
    rng = np.random.default_rng(seed)
    rec = ring_scan(n, cols, seed)
    rec[:, 4:] = rng.uniform(0, 64, (n, cols - 4))
    rec[:, :3] += noise * rng.standard_normal((n, 3))
    return rec


def claimed(tmp_path, rec: np.ndarray) -> int | None:
    """The column count read_scan_raw (default 4 columns) says the file reads as, or None when
    it reads the file as 4 columns."""
    import re

    from trav.io import read_scan_raw

    p = tmp_path / "scan.bin"
    rec.astype(np.float32).tofile(p)
    try:
        read_scan_raw(p)
    except TravError as e:
        return int(re.search(r"reads as (\d+) float32 columns", str(e)).group(1))
    return None


def step_ratio(rec: np.ndarray, cols: int) -> float:
    """The rule written out: median step between consecutive usable x, y, z read as 4 columns
    over the same read as ``cols`` (the first 10,080 values)."""
    flat = rec.astype(np.float32).ravel()[:10080]

    def median_step(c):
        xyz = flat[: len(flat) // c * c].reshape(-1, c)[:, :3].astype(np.float64)
        xyz = xyz[np.isfinite(xyz).all(1) & (xyz != 0).any(1)]
        return np.median(np.linalg.norm(np.diff(xyz, axis=0), axis=1))

    return float(median_step(4) / median_step(cols))


def test_far_returns_among_near_ones_do_not_hide_the_columns(tmp_path):
    # every 10th point a far return (80 m among 10 m): the median step stays the neighbours' ~2 cm;
    # a root-mean-square step would be the jumps' and read "as 4" no rougher than "as 5"
    rec = driver_scan(4000, 5)
    rec[3::10, :3] *= 8.0
    assert claimed(tmp_path, rec) == 5


def test_the_smoothness_factor_is_five(tmp_path):
    near, far = driver_scan(4000, 5, noise=4.4), driver_scan(4000, 5, noise=5.4)
    assert 5 < step_ratio(near, 5) < 6 and 4 < step_ratio(far, 5) < 5  # the cases sit either side
    assert claimed(tmp_path, near) == 5
    assert claimed(tmp_path, far) is None


def test_the_heuristic_names_5_to_16_columns_and_no_more(tmp_path):
    from trav.io import read_scan_raw

    assert claimed(tmp_path, driver_scan(4000, 9)) == 9  # Ouster's x, y, z, intensity, t, reflectivity, ring, ambient, range
    assert claimed(tmp_path, driver_scan(4000, 12)) == 12
    assert claimed(tmp_path, driver_scan(4000, 16)) == 16
    # 17 columns lie past what it tries: read as 4 (the docs say to declare such a scan's columns)
    assert claimed(tmp_path, driver_scan(4000, 17)) is None
    names = ["x", "y", "z", "intensity", *[f"c{i}" for i in range(13)]]
    out = read_scan_raw(tmp_path / "scan.bin", fields=names)
    np.testing.assert_array_equal(out, driver_scan(4000, 17)[:, :4])
