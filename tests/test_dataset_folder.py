import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from trav.datasets.folder import FolderDataset
from trav.io import DataError


def test_round_trip_frames_poses_gt(folder_drive: Path):
    ds = FolderDataset(root=str(folder_drive))
    assert ds.available_sequences() == ["s0", "s1"]
    assert ds.sequence_names("train") == ["s0"] and ds.sequence_names("test") == ["s1"]
    assert ds.sequence_names("val") == ["s0"]
    (seq,) = ds.sequences("test")
    assert len(seq) == 5 and seq.has_poses and seq.pose_valid.all()
    # the TUM trajectory drives along x at 1 m/s, frames every 0.5 s
    np.testing.assert_allclose(seq.poses[:, 0, 3], np.arange(5) * 0.5, atol=1e-9)
    f = seq[2]
    assert f.image.shape == (48, 64, 3) and f.image.dtype == np.uint8
    assert f.points.dtype == np.float32 and f.points.shape[1] == 4
    assert f.point_classes.shape == (len(f.points),)
    assert set(np.unique(f.gt)) == {1, 255}  # ground traversable, sky ignored
    assert f.pose is not None and f.pose[0, 3] == pytest.approx(1.0)
    assert f.key == "s1_0002"
    # the future of frame 0: its own pose, then the next trajectory poses
    fut = seq.future_poses(0, 100)
    assert len(fut) == 101 and fut[1, 0, 3] == pytest.approx(0.1)


def test_sequences_override_and_unknown_split(folder_drive: Path):
    ds = FolderDataset(root=str(folder_drive), sequences=["s1"])
    assert ds.sequence_names("train") == ["s1"]
    with pytest.raises(ValueError, match="unknown split"):
        ds.sequence_names("nope")
    with pytest.raises(FileNotFoundError, match="not found"):
        FolderDataset(root=str(folder_drive), sequences=["zz"]).sequences()


def test_drive_without_poses_loads(tmp_path: Path):
    from tests.conftest import write_folder_drive

    root = write_folder_drive(tmp_path / "d", with_poses=False)
    (seq,) = FolderDataset(root=str(root), sequences=["s0"]).sequences()
    assert not seq.has_poses and seq[0].pose is None and len(seq.future_poses(0, 10)) == 0


def test_frames_outside_trajectory_have_no_pose(folder_drive: Path):
    p = folder_drive / "s0" / "poses.txt"
    rows = np.loadtxt(p)
    np.savetxt(p, rows[rows[:, 0] <= 1.05], fmt="%.6f")  # covers frames at 0, 0.5, 1.0 only
    (seq,) = FolderDataset(root=str(folder_drive), sequences=["s0"]).sequences()
    assert seq.pose_valid.tolist() == [True, True, True, False, False]
    assert seq[4].pose is None


# ---- bad input: one clear error naming the file -------------------------------------------

def _seq(root):
    return FolderDataset(root=str(root), sequences=["s0"]).sequences()[0]


def test_truncated_bin(folder_drive: Path):
    p = folder_drive / "s0" / "lidar" / "0001.bin"
    p.write_bytes(p.read_bytes()[:-3])
    with pytest.raises(DataError, match=r"0001\.bin.*not a whole number of 16-byte records.*truncated"):
        _seq(folder_drive)[1]


def test_nan_records_are_no_returns(folder_drive: Path):
    """Organised Ouster / ROS clouds mark no-returns with NaN: dropped and counted like x=y=z=0
    records, per-point labels kept aligned; a NaN intensity of a real return becomes 0."""
    p = folder_drive / "s0" / "lidar" / "0001.bin"
    a = np.fromfile(p, "<f4").reshape(-1, 4)
    n = len(a)
    assert np.any(a[:, :3] != 0, axis=1).all()  # the fixture's scan has no no-return yet
    a[3, :3] = np.nan  # a NaN no-return
    a[7, 1] = np.inf  # an inf one
    a[9, :3] = 0.0  # a zero one
    a[11, 3] = np.nan  # a real return with a NaN intensity
    a.tofile(p)
    f = _seq(folder_drive)[1]
    keep = np.ones(n, bool)
    keep[[3, 7, 9]] = False
    assert len(f.points) == n - 3 and f.no_returns == 3
    np.testing.assert_array_equal(f.points[:, :3], a[keep, :3])
    assert np.isfinite(f.points).all() and f.points[11 - 3, 3] == 0.0
    labels = (np.fromfile(folder_drive / "s0" / "point_classes" / "0001.label", "<u4") & 0xFFFF)
    np.testing.assert_array_equal(f.point_classes, labels[keep])


def test_scan_of_only_nan_is_a_frame_without_points(folder_drive: Path):
    p = folder_drive / "s0" / "lidar" / "0001.bin"
    a = np.fromfile(p, "<f4").reshape(-1, 4)
    a[:, :3] = np.nan
    a.tofile(p)
    f = _seq(folder_drive)[1]
    assert f.points.shape == (0, 4) and f.no_returns == len(a) and len(f.point_classes) == 0


@pytest.mark.parametrize("content", [b"", np.zeros(40, "<f4").tobytes()], ids=["empty", "all_zero"])
def test_empty_or_all_zero_scan_is_predicted_but_not_labelled(folder_drive: Path, tmp_path: Path, content: bytes):
    """The reader keeps the frame (0 points; predict runs it on the image alone, counted); the
    label stage records it as skipped with the reason, and labels the rest."""
    (folder_drive / "s0" / "lidar" / "0000.bin").write_bytes(content)
    np.zeros(len(content) // 16, "<u4").tofile(folder_drive / "s0" / "point_classes" / "0000.label")
    f = _seq(folder_drive)[0]
    assert f.points.shape == (0, 4) and f.no_returns == len(content) // 16
    from tests.test_run import compose_cfg
    from trav.run import run

    out = tmp_path / "run"
    cfg = compose_cfg(["dataset=folder", f"dataset.root={folder_drive}", "stages=[label]", "labeler=footprint",
                       "dataset.sequences=[s0]"])
    run(cfg, out)
    store = Path((out / "labels" / "store.txt").read_text().strip())
    manifest = json.loads((store / "manifest.json").read_text())
    assert "s0/0000: scan has no valid points" in json.dumps(manifest)


def test_missing_calibration(folder_drive: Path):
    (folder_drive / "s0" / "calib.yaml").unlink()
    with pytest.raises(DataError, match=r"s0/calib\.yaml: calibration file not found"):
        _seq(folder_drive)


@pytest.mark.parametrize(
    "text,match",
    [("K: [[1, 0]\n  bad: :", "malformed YAML"), ("K: [[1,0,0],[0,1,0],[0,0,1]]\n", "misses keys"),
     ("K: [[1,0],[0,1]]\nT_cam_lidar: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\nimage_size: [4, 4]\n", "3x3")],
    ids=["yaml", "keys", "shape"],
)
def test_malformed_calibration(folder_drive: Path, text: str, match: str):
    (folder_drive / "s0" / "calib.yaml").write_text(text)
    with pytest.raises(DataError, match=rf"calib\.yaml.*{match}"):
        _seq(folder_drive)


def test_unreadable_image(folder_drive: Path):
    (folder_drive / "s0" / "images" / "0003.png").write_bytes(b"not a png")
    with pytest.raises(DataError, match=r"0003\.png: unreadable image"):
        _seq(folder_drive)[3]


def test_poses_shorter_than_frames(folder_drive: Path):
    rows = np.tile(np.eye(4)[:3].ravel(), (3, 1))  # 12-column, one per frame, but 3 for 5 frames
    np.savetxt(folder_drive / "s0" / "poses.txt", rows)
    with pytest.raises(DataError, match=r"poses\.txt: 3 poses for 5 frames"):
        _seq(folder_drive)


def test_image_size_mismatch(folder_drive: Path):
    c = yaml.safe_load((folder_drive / "s0" / "calib.yaml").read_text())
    c["image_size"] = [32, 24]
    (folder_drive / "s0" / "calib.yaml").write_text(yaml.safe_dump(c))
    with pytest.raises(DataError, match="image_size"):
        _seq(folder_drive)[0]
