"""Inputs that used to give a wrong result with no word (issue 23): each is now an error that
names the file, or is read correctly when the user says what the file is."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from tests.conftest import write_folder_drive
from trav.datasets.folder import FolderDataset
from trav.io import DataError, read_probability_png, read_scan_raw, write_png


def _ordered_scan(n_beams: int = 16, n_az: int = 512, seed: int = 0) -> np.ndarray:
    """(n_beams * n_az, 5) float32 x, y, z, intensity, ring in beam order, as a driver writes it."""
    rng = np.random.default_rng(seed)
    az = np.linspace(0, 2 * np.pi, n_az, endpoint=False)
    rows = []
    for b in range(n_beams):
        r = 6.0 + np.sin(3 * az)
        z = np.full(n_az, -1.0 + 0.05 * b)
        rows.append(np.stack([r * np.cos(az), r * np.sin(az), z, rng.uniform(0, 1, n_az), np.full(n_az, b)], 1))
    return np.concatenate(rows).astype("<f4")


def _set_calib(seq_dir: Path, **keys) -> None:
    calib = yaml.safe_load((seq_dir / "calib.yaml").read_text())
    calib.update(keys)
    (seq_dir / "calib.yaml").write_text(yaml.safe_dump(calib))


def test_five_column_scan_read_as_four_is_an_error(tmp_path):
    scan = _ordered_scan()  # 8192 records: 8192 * 5 floats is also a whole number of 4-float records
    assert (scan.size * 4) % 16 == 0
    f = tmp_path / "a.bin"
    scan.tofile(f)
    with pytest.raises(DataError, match=r"a\.bin: the file reads as 5 float32 columns.*lidar_fields"):
        read_scan_raw(f)
    got = read_scan_raw(f, ["x", "y", "z", "intensity", "ring"])
    np.testing.assert_array_equal(got, scan[:, :4])
    # 6 columns (x, y, z, intensity, ring, time) are caught as well
    six = np.concatenate([scan, scan[:, :1] * 0 + 0.1], 1)
    six.tofile(tmp_path / "six.bin")
    with pytest.raises(DataError, match="reads as 6 float32 columns"):
        read_scan_raw(tmp_path / "six.bin")


def test_real_four_column_scans_are_not_flagged(tmp_path):
    scan = _ordered_scan()[:, :4].copy()
    scan = scan[: len(scan) // 20 * 20]  # a size that fits 5 columns too
    scan.tofile(tmp_path / "ordered.bin")
    np.testing.assert_array_equal(read_scan_raw(tmp_path / "ordered.bin"), scan)
    shuffled = np.random.default_rng(1).permutation(scan)
    shuffled.tofile(tmp_path / "shuffled.bin")
    np.testing.assert_array_equal(read_scan_raw(tmp_path / "shuffled.bin"), shuffled)


def test_declared_columns_that_do_not_fit_the_file_name_the_columns(tmp_path):
    scan = _ordered_scan()[:7, :4].copy()  # 7 records of 16 bytes: not whole 20-byte records
    scan.tofile(tmp_path / "s.bin")
    with pytest.raises(DataError, match=r"s\.bin: size 112 bytes is not a whole number of 20-byte records "
                                        r"\(x, y, z, intensity, ring: float32 each\)"):
        read_scan_raw(tmp_path / "s.bin", ["x", "y", "z", "intensity", "ring"])
    # a scan without intensity gets 0 there; an unknown column is read past
    xyz_t = np.concatenate([scan[:, :3], scan[:, 3:] + 5], 1)
    xyz_t.tofile(tmp_path / "t.bin")
    got = read_scan_raw(tmp_path / "t.bin", ["x", "y", "z", "time"])
    np.testing.assert_array_equal(got[:, :3], scan[:, :3])
    assert (got[:, 3] == 0).all()
    with pytest.raises(DataError, match=r"lack \['z'\]"):
        read_scan_raw(tmp_path / "t.bin", ["x", "y", "intensity", "ring"])


def test_folder_drive_with_five_column_scans(tmp_path):
    root = write_folder_drive(tmp_path / "d", seqs=("s0",), n_frames=2)
    seq_dir = root / "s0"
    truth = {}
    for f in ("0000", "0001"):
        pts = np.fromfile(seq_dir / "lidar" / f"{f}.bin", "<f4").reshape(-1, 4)
        ring = np.arange(len(pts), dtype=np.float32)[:, None] % 16
        np.concatenate([pts, ring], 1).astype("<f4").tofile(seq_dir / "lidar" / f"{f}.bin")
        truth[f] = pts
    # 400 random-order points of 5 columns fit 500 of 4: the per-record labels' count says so
    with pytest.raises(DataError, match=r"0000\.label: 400 labels for a scan of 500 points"):
        FolderDataset(root=str(root)).sequences("all")[0][0]
    _set_calib(seq_dir, lidar_fields=["x", "y", "z", "intensity", "ring"])
    seq = FolderDataset(root=str(root)).sequences("all")[0]
    for frame in seq:
        np.testing.assert_array_equal(frame.points, truth[frame.frame_id])
        assert len(frame.point_classes) == len(frame.points)  # labels still one per record
    _set_calib(seq_dir, lidar_fields="x y z")
    with pytest.raises(DataError, match=r"calib\.yaml: lidar_fields: expected a list"):
        FolderDataset(root=str(root)).sequences("all")


def test_duplicate_frame_id_names_the_line(tmp_path):
    root = write_folder_drive(tmp_path / "d", seqs=("s0",), n_frames=3)
    frames = root / "s0" / "frames.txt"
    frames.write_text("# id stamp\n0000 0.0\n0001 0.5\n\n0001 1.0\n")
    with pytest.raises(DataError, match=r"frames\.txt: line 5: frame id 0001 is listed twice \(first on line 3\)"):
        FolderDataset(root=str(root)).sequences("all")


def test_png_and_jpg_of_one_frame_name_both(tmp_path):
    root = write_folder_drive(tmp_path / "d", seqs=("s0",), n_frames=2)
    img = cv2.imread(str(root / "s0" / "images" / "0001.png"))
    cv2.imwrite(str(root / "s0" / "images" / "0001.jpg"), img)
    with pytest.raises(DataError, match=r"images: frame 0001 has two images, 0001\.jpg and 0001\.png"):
        FolderDataset(root=str(root)).sequences("all")


def test_a_prediction_png_that_cannot_be_written_is_an_error(tmp_path):
    (tmp_path / "0001.png").mkdir()  # a folder in the way
    with pytest.raises(DataError, match=r"0001\.png: cannot write PNG"):
        write_png(tmp_path / "0001.png", np.zeros((4, 4), np.uint8))


def test_no_unchecked_image_write_in_trav():
    """Every PNG trav writes goes through a checked writer (``cv2.imwrite`` returns False on
    failure instead of raising): a bare call is allowed only inside ``if not``."""
    repo = Path(__file__).resolve().parents[1]
    bare = []
    for py in (repo / "trav").rglob("*.py"):
        for n, line in enumerate(py.read_text().splitlines(), 1):
            if "cv2.imwrite(" in line and "if not cv2.imwrite(" not in line:
                bare.append(f"{py.relative_to(repo)}:{n}")
    assert not bare, f"unchecked cv2.imwrite: {bare}"


def test_sixteen_bit_prediction_png_is_refused(tmp_path):
    cv2.imwrite(str(tmp_path / "p16.png"), np.full((4, 5), 60000, np.uint16))
    with pytest.raises(DataError, match=r"p16\.png: prediction PNG is single-channel uint16; expected "
                                        r"single-channel 8-bit"):
        read_probability_png(tmp_path / "p16.png")
    cv2.imwrite(str(tmp_path / "rgb.png"), np.zeros((4, 5, 3), np.uint8))
    with pytest.raises(DataError, match="3-channel uint8"):
        read_probability_png(tmp_path / "rgb.png")
    cv2.imwrite(str(tmp_path / "p8.png"), np.full((4, 5), 204, np.uint8))
    np.testing.assert_allclose(read_probability_png(tmp_path / "p8.png"), 0.8)


def test_sixteen_bit_prediction_pngs_stop_the_map_stage(tmp_path):
    from tests.test_run import compose_cfg
    from trav.run import run

    root = write_folder_drive(tmp_path / "drive")
    cfg = compose_cfg(["dataset=folder", f"dataset.root={root}", "stages=[map]"])
    d = tmp_path / "run" / "predictions" / "s1"
    d.mkdir(parents=True)
    for f in ("0000", "0001", "0002", "0003", "0004"):
        cv2.imwrite(str(d / f"{f}.png"), np.full((48, 64), 65535, np.uint16))
    with pytest.raises(DataError, match="prediction PNG is single-channel uint16"):
        run(cfg, tmp_path / "run")


@pytest.mark.parametrize("edit, message", [
    (lambda r: r.__setitem__((5, 0), r[4, 0]), r"line 6: stamp 0\.400000 s repeats line 5's 0\.400000 s"),
    (lambda r: r.__setitem__((5, 0), 0.1), r"line 6: stamp 0\.100000 s goes back from line 5's 0\.400000 s"),
    (lambda r: r.__setitem__((slice(7, 9), slice(4, 8)), 0.0), r"line 8: quaternion qx qy qz qw is all zeros"),
])
def test_poses_file_names_the_bad_line(tmp_path, edit, message):
    root = write_folder_drive(tmp_path / "d", seqs=("s0",), n_frames=2)
    poses = root / "s0" / "poses.txt"
    rows = np.loadtxt(poses)
    edit(rows)
    np.savetxt(poses, rows, fmt="%.6f")
    with pytest.raises(DataError, match=r"poses\.txt: " + message):
        FolderDataset(root=str(root)).sequences("all")


def test_same_size_same_mtime_replacement_changes_the_fingerprint(tmp_path):
    """``cp -p`` / ``rsync -a`` / ``tar``: another scan of the same size with the old mtime. The
    store's fingerprint must change, or the frame keeps the label made from the old scan."""
    import os
    import shutil

    root = write_folder_drive(tmp_path / "d", seqs=("s0",), n_frames=2)
    seq = FolderDataset(root=str(root)).sequences("all")[0]
    scan = root / "s0" / "lidar" / "0001.bin"
    before = seq.fingerprint(1), seq.fingerprint(0)
    st = scan.stat()
    other = tmp_path / "other.bin"
    data = bytearray(scan.read_bytes())
    data[:4] = b"\x00\x00\x80\x3f"  # x of the first point: 1.0
    other.write_bytes(bytes(data))
    os.utime(other, ns=(st.st_atime_ns, st.st_mtime_ns))
    shutil.copy2(other, tmp_path / "staged.bin")  # what cp -p does: content, then the old times
    os.replace(tmp_path / "staged.bin", scan)
    assert scan.stat().st_size == st.st_size and scan.stat().st_mtime_ns == st.st_mtime_ns
    assert seq.fingerprint(1) != before[0]
    assert seq.fingerprint(0) == before[1]  # the other frame's files are untouched
