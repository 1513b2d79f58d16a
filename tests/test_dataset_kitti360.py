"""The `kitti360` adapter on a tiny drive written in KITTI-360's published formats."""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from trav.datasets.kitti360 import KITTI360_CLASSES, Kitti360Dataset
from trav.geometry.projection import project_points
from trav.io import DataError

DRIVE = "2013_05_28_drive_0000_sync"
W, H = 64, 40
K = np.array([[50.0, 0.0, 31.0], [0.0, 52.0, 20.5], [0.0, 0.0, 1.0]])
IMAGES, SCANS = [0, 1, 2, 3, 4, 5], [0, 1, 2, 3, 4, 7]  # frames = 0..4
POSED = [1, 2, 4]  # "only frames where the car moved have a pose"
T0 = "2013-05-28 08:46:02.903981936"


def rigid(euler_deg, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", euler_deg, degrees=True).as_matrix()
    T[:3, 3] = t
    return T


# unrectified cam0 -> velodyne: cam z = velo x, cam x = -velo y, cam y = -velo z, plus a tilt
T_VELO_CAM = np.eye(4)
T_VELO_CAM[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]) @ Rotation.from_euler(
    "x", 3, degrees=True
).as_matrix()
T_VELO_CAM[:3, 3] = [0.8, -0.3, -0.1]
R_RECT = Rotation.from_euler("xyz", [1.0, -2.0, 0.5], degrees=True).as_matrix()
T_POSE_CAM = rigid([-90.0, 0.0, -90.0], [1.5, 0.0, -0.3])  # cam0 -> IMU ("pose" frame)
P_RECT = np.array([0.6, -0.4, 8.0])  # a point in the rectified camera frame
UV_EXPECTED = (K @ P_RECT)[:2] / P_RECT[2]


def world_pose(frame: int) -> np.ndarray:
    """T_world_imu of a posed frame: driving along +x with a little yaw."""
    return rigid([0.0, 0.0, 2.0 * frame], [1.2 * frame, 0.3 * frame, 0.0])


def fmt(a) -> str:
    return " ".join(f"{v:.12e}" for v in np.ravel(a))


def write_drive(root: Path, drive: str = DRIVE, *, timestamps=True, poses=True, calib=True) -> None:
    img_dir = root / "data_2d_raw" / drive / "image_00" / "data_rect"
    scan_dir = root / "data_3d_raw" / drive / "velodyne_points" / "data"
    sem_dir = root / "data_2d_semantics" / "train" / drive / "image_00" / "semantic"
    for d in (img_dir, scan_dir, sem_dir):
        d.mkdir(parents=True)
    rng = np.random.default_rng(1)
    for i in IMAGES:
        cv2.imwrite(str(img_dir / f"{i:010d}.png"), rng.integers(0, 255, (H, W, 3), dtype=np.uint8))
    p_velo = T_VELO_CAM @ np.r_[R_RECT.T @ P_RECT, 1.0]
    for i in SCANS:
        pts = rng.normal(0, 10, (200, 4)).astype("<f4")
        pts[:, 3] = rng.random(200)
        pts[0, :3] = p_velo[:3]
        pts.tofile(scan_dir / f"{i:010d}.bin")
    sem = np.full((H, W), 7, np.uint8)  # road
    sem[:10] = 23  # sky
    sem[10:20, :20] = 26  # car
    sem[10:20, 20:] = 11  # building
    for i in (0, 2):
        cv2.imwrite(str(sem_dir / f"{i:010d}.png"), sem)
    if timestamps:
        t0 = np.datetime64(T0.replace(" ", "T"), "ns")
        lines = [str(t0 + np.timedelta64(100_000_000 * k + 37 * k, "ns")).replace("T", " ") for k in range(8)]
        (img_dir.parent / "timestamps.txt").write_text("\n".join(lines) + "\n")
    if poses:
        (root / "data_poses" / drive).mkdir(parents=True)
        (root / "data_poses" / drive / "poses.txt").write_text(
            "".join(f"{i} {fmt(world_pose(i)[:3])}\n" for i in POSED)
        )
    if calib:
        c = root / "calibration"
        c.mkdir(exist_ok=True)
        (c / "calib_cam_to_velo.txt").write_text(fmt(T_VELO_CAM[:3]) + "\n")
        (c / "calib_cam_to_pose.txt").write_text(
            f"image_00: {fmt(T_POSE_CAM[:3])}\nimage_01: {fmt(rigid([1, 2, 3], [0.5, 0.6, 0.1])[:3])}\n"
        )
        P1 = np.hstack([K, K @ np.array([[-0.6], [0.0], [0.0]])])
        (c / "perspective.txt").write_text(
            "calib_time: 09-Jan-2012 13:57:47\ncorner_dist: 9.950000e-02\n"
            f"S_00: 1.392000e+03 5.120000e+02\nK_00: {fmt(np.eye(3))}\n"
            f"S_rect_00: {W:.6e} {H:.6e}\nR_rect_00: {fmt(R_RECT)}\n"
            f"P_rect_00: {fmt(np.hstack([K, np.zeros((3, 1))]))}\n"
            f"S_rect_01: {W:.6e} {H:.6e}\nR_rect_01: {fmt(np.eye(3))}\nP_rect_01: {fmt(P1)}\n"
        )


def write_kitti360_fixture(root: Path) -> tuple[Path, str]:
    """A tiny KITTI-360 root with one drive; returns ``(root, drive name)``."""
    write_drive(root)
    return root, DRIVE


@pytest.fixture
def root(tmp_path: Path) -> Path:
    write_drive(tmp_path)
    return tmp_path


def test_frames_are_images_with_scans_and_timestamps(root: Path):
    ds = Kitti360Dataset(root=str(root))
    assert ds.available_sequences() == [DRIVE]
    seq = ds.load_sequence(DRIVE)
    assert seq.frame_ids == [f"{i:010d}" for i in range(5)]
    t0 = datetime(2013, 5, 28, 8, 46, 2, tzinfo=timezone.utc).timestamp() + 0.903981936
    np.testing.assert_allclose(seq.timestamps, t0 + np.arange(5) * (0.1 + 37e-9), atol=1e-6)
    assert seq.timestamps[1] - seq.timestamps[0] == pytest.approx(0.1 + 37e-9, abs=1e-6)
    f = seq[3]
    assert f.frame_id == "0000000003" and f.image.shape == (H, W, 3)
    assert f.points.dtype == np.float32 and f.points.shape == (200, 4) and f.point_classes is None
    assert f.calib.image_size == (W, H) and f.calib.dist is None


def test_rectified_projection(root: Path):
    f = Kitti360Dataset(root=str(root)).load_sequence(DRIVE)[0]
    np.testing.assert_allclose(f.calib.K, K)
    proj = project_points(f.points[:1], f.calib)
    assert proj.valid[0]
    np.testing.assert_allclose(proj.uv[0], UV_EXPECTED, atol=1e-6)
    np.testing.assert_allclose(proj.depth[0], P_RECT[2], atol=1e-6)


def test_poses_compose_calibration_and_interpolate(root: Path):
    seq = Kitti360Dataset(root=str(root)).load_sequence(DRIVE)
    np.testing.assert_array_equal(seq.pose_valid, [False, True, True, True, True])
    assert len(seq.trajectory) == len(POSED)
    T_pose_velo = T_POSE_CAM @ np.linalg.inv(T_VELO_CAM)
    for i in (1, 2, 4):
        np.testing.assert_allclose(seq.poses[i], world_pose(i) @ T_pose_velo, atol=1e-9)
    assert seq[0].pose is None  # before the first posed frame
    # frame 3 lies between posed frames 2 and 4: its LiDAR origin halfway between theirs
    mid = 0.5 * (seq.poses[2][:3, 3] + seq.poses[4][:3, 3])
    np.testing.assert_allclose(seq[3].pose[:3, 3], mid, atol=1e-6)
    # a velodyne point maps to the same world point through pose and calibration
    p_velo = seq[2].points[0, :3].astype(np.float64)
    via_cam = world_pose(2) @ T_POSE_CAM @ np.r_[np.linalg.inv(T_VELO_CAM)[:3] @ np.r_[p_velo, 1.0], 1.0]
    np.testing.assert_allclose(seq.poses[2] @ np.r_[p_velo, 1.0], via_cam, atol=1e-9)


def test_gt_by_class_name(root: Path):
    seq = Kitti360Dataset(root=str(root)).load_sequence(DRIVE)
    f = seq[0]
    assert f.gt.dtype == np.uint8 and f.pixel_classes.dtype == np.int32
    assert f.gt[30, 5] == 1 and f.gt[2, 5] == 255 and f.gt[15, 5] == 0 and f.gt[15, 40] == 0
    assert seq[1].gt is None  # frame 1 has no semantic label image
    g = Kitti360Dataset(root=str(root), traversable_classes=["road", "car"], ignore_classes=["building"])
    fg = g.load_sequence(DRIVE)[0]
    assert fg.gt[15, 5] == 1 and fg.gt[15, 40] == 255 and fg.gt[2, 5] == 0
    assert KITTI360_CLASSES[7] == "road" and KITTI360_CLASSES[23] == "sky" and KITTI360_CLASSES[44] == "unknown object"
    with pytest.raises(ValueError, match="roads"):
        Kitti360Dataset(root=str(root), traversable_classes=["roads"])


def test_without_timestamps_frame_over_ten(tmp_path: Path):
    write_drive(tmp_path, timestamps=False)
    seq = Kitti360Dataset(root=str(tmp_path)).load_sequence(DRIVE)
    np.testing.assert_allclose(seq.timestamps, np.arange(5) / 10.0)
    np.testing.assert_allclose(seq.trajectory.times, np.array(POSED) / 10.0)


def test_without_poses_loads(tmp_path: Path):
    write_drive(tmp_path, poses=False)
    seq = Kitti360Dataset(root=str(tmp_path)).load_sequence(DRIVE)
    assert not seq.has_poses and not seq.pose_valid.any() and seq[2].pose is None
    assert len(seq[2].points) == 200


def test_missing_calibration_lists_every_place_looked(tmp_path: Path):
    write_drive(tmp_path, calib=False)
    cr = tmp_path / "elsewhere"
    with pytest.raises(DataError, match="perspective.txt") as e:
        Kitti360Dataset(root=str(tmp_path), calib_root=str(cr)).load_sequence(DRIVE)
    assert str(cr / "perspective.txt") in str(e.value)
    assert str(tmp_path / "calibration" / "perspective.txt") in str(e.value)


def test_calib_root_override(root: Path, tmp_path_factory):
    other = tmp_path_factory.mktemp("calib")
    (root / "calibration").rename(other / "cal")
    seq = Kitti360Dataset(root=str(root), calib_root=str(other / "cal")).load_sequence(DRIVE)
    assert seq.calib.image_size == (W, H)


def test_split_and_sequence_override(root: Path):
    other = "2013_05_28_drive_0009_sync"
    write_drive(root, other, calib=False)
    split = {"train": [DRIVE], "test": [other]}
    ds = Kitti360Dataset(root=str(root), split=split)
    assert [s.name for s in ds.sequences("test")] == [other]
    assert ds.sequence_names("val") == [DRIVE]
    ov = Kitti360Dataset(root=str(root), split=split, sequences=[other, DRIVE])
    assert [s.name for s in ov.sequences("train")] == [other, DRIVE]
    assert Kitti360Dataset(root=str(root), sequences=[9, "0"]).sequence_names("test") == [other, DRIVE]


def test_truncated_scan_names_the_file(root: Path):
    p = root / "data_3d_raw" / DRIVE / "velodyne_points" / "data" / "0000000002.bin"
    p.write_bytes(p.read_bytes()[:-3])
    seq = Kitti360Dataset(root=str(root)).load_sequence(DRIVE)
    with pytest.raises(DataError, match=r"0000000002\.bin.*not a whole number of 16-byte records.*truncated"):
        seq[2]


def test_malformed_pose_line_names_the_file(root: Path):
    p = root / "data_poses" / DRIVE / "poses.txt"
    p.write_text(p.read_text() + "5 1 2 3\n")
    with pytest.raises(DataError, match=r"poses.txt:4: .*4 values, expected 13"):
        Kitti360Dataset(root=str(root)).load_sequence(DRIVE)


def test_fingerprint_follows_the_frame_files_and_poses(root: Path):
    import os

    seq = Kitti360Dataset(root=str(root)).load_sequence(DRIVE)
    before = [seq.fingerprint(i) for i in range(len(seq))]
    scan = root / "data_3d_raw" / DRIVE / "velodyne_points" / "data" / "0000000002.bin"
    os.utime(scan, ns=(1, 1))
    after = [seq.fingerprint(i) for i in range(len(seq))]
    assert [a != b for a, b in zip(before, after, strict=True)] == [False, False, True, False, False]
    os.utime(root / "data_poses" / DRIVE / "poses.txt", ns=(1, 1))
    assert all(a != b for a, b in zip(after, [seq.fingerprint(i) for i in range(len(seq))], strict=True))


def test_non_rigid_pose_names_the_file(root: Path):
    p = root / "data_poses" / DRIVE / "poses.txt"
    first, *rest = p.read_text().splitlines()
    vals = first.split()
    vals[1] = str(2 * float(vals[1]) + 1.0)  # R[0, 0] scaled: no longer a rotation
    p.write_text("\n".join([" ".join(vals), *rest]) + "\n")
    with pytest.raises(DataError, match=r"poses\.txt: pose 0 .*not a rotation"):
        Kitti360Dataset(root=str(root)).load_sequence(DRIVE)


def test_pose_gap_limit(root: Path):
    # posed frames 1, 2, 4: frame 3 lies in a 0.2 s gap
    assert Kitti360Dataset(root=str(root)).load_sequence(DRIVE).pose_valid.tolist() == [False, True, True, True, True]
    seq = Kitti360Dataset(root=str(root), max_pose_gap_s=0.15).load_sequence(DRIVE)
    assert seq.pose_valid.tolist() == [False, True, True, False, True]


def test_label_image_of_another_size_names_the_file(root: Path):
    sem = root / "data_2d_semantics" / "train" / DRIVE / "image_00" / "semantic" / "0000000002.png"
    assert sem.is_file()
    cv2.imwrite(str(sem), np.zeros((H // 2, W // 2), np.uint8))
    with pytest.raises(DataError, match=r"0000000002\.png.*label image is 32x20"):
        Kitti360Dataset(root=str(root)).load_sequence(DRIVE)[2]
