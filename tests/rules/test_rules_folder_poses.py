"""The folder reader's ``poses.txt`` (``read_poses``, ``trav/datasets/folder.py``) word for
word: each malformed file's one-line error (missing, ragged rows, a non-number, no rows, a
NaN), a one-row file, and the warning for gaps between poses, which names the gap count and
the *longest* gap with its start; and ``frame_images`` skipping a non-image file between two
frames' images.

The files are written here line by line, so each expected message is known in advance.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from trav.datasets.folder import frame_images, read_poses
from trav.errors import TravError

TUM = "{t} 0 0 0 0 0 0 1"  # t tx ty tz qx qy qz qw: the identity at time t


def write(tmp_path, *lines: str):
    p = tmp_path / "poses.txt"
    p.write_text("\n".join(lines) + "\n")
    return p


def error(path, stamps=np.zeros(0)) -> str:
    with pytest.raises(TravError) as e:
        read_poses(path, stamps)
    return str(e.value)


def test_a_missing_poses_file_is_named(tmp_path):
    assert error(tmp_path / "poses.txt") == f"{tmp_path / 'poses.txt'}: poses file not found"


def test_rows_of_two_widths_are_named_with_both_counts(tmp_path):
    p = write(tmp_path, TUM.format(t=0), TUM.format(t=1) + " 7")
    assert error(p) == f"{p}: rows have different column counts [8, 9]"


def test_a_non_number_is_named(tmp_path):
    p = write(tmp_path, TUM.format(t=0), TUM.format(t="one"))
    assert error(p) == f"{p}: non-numeric value in poses file"


def test_a_file_of_only_comments_is_empty(tmp_path):
    p = write(tmp_path, "# t tx ty tz qx qy qz qw", "", "   # nothing")
    assert error(p) == f"{p}: poses file is empty"


def test_a_nan_is_named(tmp_path):
    p = write(tmp_path, TUM.format(t=0), TUM.format(t="nan"))
    assert error(p) == f"{p}: poses contain NaN or inf"


def test_a_single_tum_row_is_a_trajectory_of_one_pose(tmp_path):
    traj = read_poses(write(tmp_path, "# one pose", TUM.format(t=2.5)), np.array([2.5]))
    assert len(traj) == 1 and traj.times.tolist() == [2.5]


def test_the_gap_warning_names_the_count_and_the_longest_gap(tmp_path, caplog):
    # gaps longer than 0.5 s: 0.2 -> 1.2 (1.0 s) and 1.3 -> 3.3 (2.0 s, the longest, second)
    stamps = [0.0, 0.1, 0.2, 1.2, 1.3, 3.3, 3.4]
    p = write(tmp_path, *[TUM.format(t=t) for t in stamps])
    with caplog.at_level(logging.WARNING, logger="trav.datasets.folder"):
        traj = read_poses(p, np.array(stamps), max_gap_s=0.5)
    assert traj.max_gap_s == 0.5 and traj.gaps().tolist() == [[0.2, 1.2], [1.3, 3.3]]
    assert [r.getMessage() for r in caplog.records] == [
        f"{p}: 2 gap(s) between poses longer than dataset.max_pose_gap_s=0.5 s (longest 2.00 s "
        "from t=1.300 s); frames inside them get no pose and are not labelled"]
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="trav.datasets.folder"):
        read_poses(p, np.array(stamps))  # no max_gap_s: interpolate across any gap, no word
    assert caplog.records == []


def test_a_non_image_file_between_two_frames_images_is_skipped(tmp_path):
    for name in ("000000.png", "000000.txt", "000001.jpg", "000002.JPEG", "Thumbs.db"):
        (tmp_path / name).write_bytes(b"")
    assert {k: p.name for k, p in frame_images(tmp_path).items()} == {
        "000000": "000000.png", "000001": "000001.jpg", "000002": "000002.JPEG"}


def test_a_repeated_and_a_backward_stamp_are_named_with_their_lines(tmp_path):
    # tx differs from t in every row, so a message built from the wrong column shows
    p = write(tmp_path, "# header", "1.0 5 0 0 0 0 0 1", "2.0 6 0 0 0 0 0 1", "2.0 7 0 0 0 0 0 1")
    assert error(p) == (f"{p}: line 4: stamp 2.000000 s repeats line 3's 2.000000 s (1 such rows); "
                        "TUM rows must be sorted by time with no duplicates (sort the file, drop "
                        "repeated rows)")
    p = write(tmp_path, "1.0 5 0 0 0 0 0 1", "3.0 6 0 0 0 0 0 1", "2.5 7 0 0 0 0 0 1", "2.0 8 0 0 0 0 0 1")
    assert error(p) == (f"{p}: line 3: stamp 2.500000 s goes back from line 2's 3.000000 s (2 such rows); "
                        "TUM rows must be sorted by time with no duplicates (sort the file, drop "
                        "repeated rows)")


def test_only_an_all_zero_quaternion_is_refused(tmp_path):
    # qx = 1 (a half turn about x) and a quaternion of norm exactly 1e-9 are rotations
    p = write(tmp_path, "0 0 0 0 1 0 0 0", "1 0 0 0 0 0 0 1e-9")
    assert np.linalg.norm([0, 0, 0, 1e-9]) == 1e-9
    traj = read_poses(p, np.zeros(0))
    np.testing.assert_allclose(traj.poses[0, :3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    np.testing.assert_allclose(traj.poses[1], np.eye(4), atol=1e-12)
    p = write(tmp_path, "0 0 0 0 0 0 0 1", "1 0 0 0 0 0 0 0", "2 0 0 0 0 0 0 0")
    assert error(p) == (f"{p}: line 2: quaternion qx qy qz qw is all zeros, not a rotation (2 such rows); "
                        "write the pose's real orientation (identity: 0 0 0 1)")


def test_a_12_column_file_needs_one_pose_per_frame(tmp_path):
    row = "1 0 0 0 0 1 0 0 0 0 1 0"
    p = write(tmp_path, row, row)
    assert error(p, np.array([0.0, 0.1, 0.2])) == (
        f"{p}: 2 poses for 3 frames; a 12-column poses file needs exactly one row-major 3x4 pose "
        "per frame (or use the 8-column TUM format with timestamps)")
    traj = read_poses(write(tmp_path, "1 0 0 0.5 0 1 0 -2 0 0 1 3", row), np.array([0.0, 0.1]))
    assert traj.poses[0, :3, 3].tolist() == [0.5, -2.0, 3.0] and traj.poses[0, 3].tolist() == [0, 0, 0, 1]


def test_the_longest_gap_is_found_by_length_also_when_it_comes_first(tmp_path, caplog):
    stamps = [0.0, 3.0, 3.1, 4.0, 4.1]  # gaps 0 -> 3 (3.0 s, the longest) and 3.1 -> 4.0 (0.9 s)
    p = write(tmp_path, *[TUM.format(t=t) for t in stamps])
    with caplog.at_level(logging.WARNING, logger="trav.datasets.folder"):
        read_poses(p, np.array(stamps), max_gap_s=0.5)
    assert "(longest 3.00 s from t=0.000 s)" in caplog.records[0].getMessage()


def test_rows_of_another_width_name_the_two_formats(tmp_path):
    p = write(tmp_path, TUM.format(t=0) + " 1", TUM.format(t=1) + " 1")
    assert error(p) == (f"{p}: 9 columns per row; expected 8 (TUM: t tx ty tz qx qy qz qw) or 12 "
                        "(row-major 3x4 per frame)")
