"""The contracts of ``trav.datasets.calib_io``'s helpers that the adapter tests did not pin.

Written for the mutants mutmut left alive in the module (docs/mutation.md): each test
writes a small file into ``tmp_path`` and checks the exact value or the exact error
message (which names the file) of one helper. Expected values are written out by hand.
"""

from __future__ import annotations

import calendar
from pathlib import Path

import numpy as np
import pytest

from trav.datasets.calib_io import (
    find_file,
    keyed_matrix,
    read_keyed_numbers,
    read_kitti_timestamps,
    read_numeric_rows,
    read_scan_with_labels,
    unique_dirs,
)
from trav.io import DataError


def _error(fn, *args) -> str:
    with pytest.raises(DataError) as e:
        fn(*args)
    return str(e.value)


# -- find_file / unique_dirs -----------------------------------------------------------------


def test_find_file_looks_past_a_repeated_dir(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (b / "perspective.txt").write_text("x")
    assert find_file("perspective.txt", [a, a, b], "KITTI-360 calibration") == b / "perspective.txt"


def test_find_file_lists_each_place_looked_once(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    msg = _error(find_file, "perspective.txt", [a, str(a), b], "KITTI-360 calibration")
    assert msg == (f"KITTI-360 calibration 'perspective.txt' not found; looked in: "
                   f"{a / 'perspective.txt'}, {b / 'perspective.txt'}")


def test_unique_dirs_drops_none_and_repeats_after_resolving(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    (a / "sub").mkdir(parents=True)
    b.mkdir()
    assert unique_dirs([a, None, str(a), b, a / "sub" / "..", b]) == [a, b]


# -- read_numeric_rows -------------------------------------------------------------------------


def test_numeric_rows_skip_comments_and_blank_lines(tmp_path: Path) -> None:
    p = tmp_path / "poses.txt"
    p.write_text("# frame poses\n\n1 2 3\n   \n  # a comment in the middle\n4 5 6.5\n")
    got = read_numeric_rows(p, 3, "pose")
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]])


def test_numeric_rows_missing_file_is_named(tmp_path: Path) -> None:
    p = tmp_path / "poses.txt"
    assert _error(read_numeric_rows, p, 12, "pose (row-major 3x4)") == f"{p}: pose (row-major 3x4) not found"


def test_numeric_rows_non_numeric_line_is_named_with_its_number(tmp_path: Path) -> None:
    p = tmp_path / "poses.txt"
    p.write_text("# header\n1 2 x\n")
    assert _error(read_numeric_rows, p, 3, "pose") == f"{p}:2: pose line is not numeric: '1 2 x'"


def test_numeric_rows_quote_at_most_80_characters_of_a_bad_line(tmp_path: Path) -> None:
    p = tmp_path / "poses.txt"
    p.write_text("a" * 100 + " 2 3\n")
    assert _error(read_numeric_rows, p, 3, "pose") == f"{p}:1: pose line is not numeric: '{'a' * 80}'"


def test_numeric_rows_nan_is_named(tmp_path: Path) -> None:
    p = tmp_path / "poses.txt"
    p.write_text("1 nan 3\n")
    assert _error(read_numeric_rows, p, 3, "pose") == f"{p}: pose contains NaN or inf"


# -- read_keyed_numbers / keyed_matrix ---------------------------------------------------------


def test_keyed_numbers_skip_colonless_and_non_numeric_lines(tmp_path: Path) -> None:
    p = tmp_path / "perspective.txt"
    p.write_text("calib_time: 09-Jan-2012 13:57:47\na line without a colon\nP_rect_00: 1 2 3.5\n")
    got = read_keyed_numbers(p)
    assert list(got) == ["P_rect_00"]
    assert got["P_rect_00"].dtype == np.float64
    np.testing.assert_array_equal(got["P_rect_00"], [1.0, 2.0, 3.5])


def test_keyed_numbers_missing_file_is_named(tmp_path: Path) -> None:
    p = tmp_path / "perspective.txt"
    assert _error(read_keyed_numbers, p) == f"{p}: calibration file not found"


def test_keyed_matrix_missing_key_lists_the_keys_present(tmp_path: Path) -> None:
    p = tmp_path / "perspective.txt"
    table = {"S_rect_00": np.zeros(2), "R_rect_00": np.zeros(9)}
    assert _error(keyed_matrix, table, "P_rect_00", 12, p) == (
        f"{p}: no 'P_rect_00:' line (has: R_rect_00, S_rect_00)")


def test_keyed_matrix_missing_key_of_an_empty_table(tmp_path: Path) -> None:
    p = tmp_path / "perspective.txt"
    assert _error(keyed_matrix, {}, "P_rect_00", 12, p) == f"{p}: no 'P_rect_00:' line (has: none)"


def test_keyed_matrix_wrong_count_is_named(tmp_path: Path) -> None:
    p = tmp_path / "perspective.txt"
    table = {"S_rect_00": np.array([1408.0, 376.0, 1.0])}
    assert _error(keyed_matrix, table, "S_rect_00", 2, p) == f"{p}: 'S_rect_00:' has 3 numbers, expected 2"
    np.testing.assert_array_equal(keyed_matrix({"S_rect_00": np.array([1408.0, 376.0])}, "S_rect_00", 2, p),
                                  [1408.0, 376.0])


# -- read_kitti_timestamps ---------------------------------------------------------------------


def test_timestamps_missing_file_is_named(tmp_path: Path) -> None:
    p = tmp_path / "timestamps.txt"
    assert _error(read_kitti_timestamps, p) == f"{p}: timestamps file not found"


def test_timestamps_bad_line_is_named(tmp_path: Path) -> None:
    p = tmp_path / "timestamps.txt"
    p.write_text("2013-05-28 08:46:02.907422720\nnot a time\n")
    msg = _error(read_kitti_timestamps, p)
    assert msg.startswith(f"{p}: not KITTI timestamps 'YYYY-MM-DD HH:MM:SS.fffffffff' (")


def test_timestamps_finer_than_a_nanosecond_are_read_to_the_nanosecond(tmp_path: Path) -> None:
    # KITTI writes 9 digits; a 10th (picoseconds) is cut at the nanosecond, not misread
    p = tmp_path / "timestamps.txt"
    p.write_text("2013-05-28 08:46:02.907422720\n2013-05-28 08:46:02.1234567891\n")
    t0 = calendar.timegm((2013, 5, 28, 8, 46, 2))  # 1369730762
    got = read_kitti_timestamps(p)
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, [t0 + 0.907422720, t0 + 0.123456789], rtol=0, atol=1e-6)


# -- read_scan_with_labels ---------------------------------------------------------------------


def _write_scan(path: Path, records: list[list[float]]) -> None:
    np.asarray(records, dtype="<f4").tofile(path)


def _write_labels(path: Path, labels: list[int]) -> None:
    np.asarray(labels, dtype="<u4").tofile(path)


def test_scan_of_only_no_returns_gives_empty_points_and_labels(tmp_path: Path) -> None:
    scan, lab = tmp_path / "000000.bin", tmp_path / "000000.label"
    _write_scan(scan, [[0, 0, 0, 0.5], [0, 0, 0, 0.1], [np.nan, 1, 2, 0.3]])
    _write_labels(lab, [1, 2, 3])
    points, classes = read_scan_with_labels(scan, lab)
    assert points.shape == (0, 4) and points.dtype == np.float32
    assert classes is not None and classes.shape == (0,)
    points, classes = read_scan_with_labels(scan)
    assert points.shape == (0, 4) and classes is None


def test_scan_without_label_path_has_none_labels(tmp_path: Path) -> None:
    scan = tmp_path / "000000.bin"
    _write_scan(scan, [[1, 2, 3, 0.5], [0, 0, 0, 0.0], [4, 5, 6, 0.25]])
    points, classes = read_scan_with_labels(scan)
    assert classes is None
    np.testing.assert_array_equal(points, np.float32([[1, 2, 3, 0.5], [4, 5, 6, 0.25]]))
    points, classes = read_scan_with_labels(scan, tmp_path / "missing.label")
    assert classes is None


def test_scan_labels_follow_the_kept_points(tmp_path: Path) -> None:
    scan, lab = tmp_path / "000000.bin", tmp_path / "000000.label"
    _write_scan(scan, [[1, 2, 3, 0.5], [0, 0, 0, 0.0], [4, 5, 6, 0.25]])
    _write_labels(lab, [7 | (5 << 16), 9, 11])  # upper 16 bits: instance id, dropped
    points, classes = read_scan_with_labels(scan, lab)
    assert classes.dtype == np.int32
    np.testing.assert_array_equal(classes, [7, 11])


def test_scan_label_count_differing_from_the_records_is_named(tmp_path: Path) -> None:
    scan, lab = tmp_path / "000000.bin", tmp_path / "000000.label"
    _write_scan(scan, [[1, 2, 3, 0.5], [0, 0, 0, 0.0], [4, 5, 6, 0.25]])
    _write_labels(lab, [1, 2])
    assert _error(read_scan_with_labels, scan, lab) == f"{lab}: 2 labels for a scan of 3 points"
