"""The `rellis` adapter on a tiny drive written in RELLIS-3D's published formats, and on the
real sample frame in ../shared/data/rellis-3d-sample (skipped when absent)."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from trav.datasets.agreement import lidar_pixel_label_agreement
from trav.datasets.calib_io import quat_trans_to_matrix
from trav.datasets.rellis import R_OUSTER_TO_TRAV, RellisDataset
from trav.geometry.projection import project_points
from trav.io import DataError

SAMPLE = Path(__file__).resolve().parents[2] / "shared" / "data" / "rellis-3d-sample"

W, H = 64, 40
FX, FY, CX, CY = 40.0, 42.0, 31.5, 19.5
SEC = 1581624663
IMAGE_IDX = [0, 2, 4, 6, 10]  # 10 has no scan -> not a frame
N_SCANS = 8  # scans 0..7: about twice as many scans as images
# camera pose in the Ouster frame (what transforms.yaml stores): the camera looks along the
# Ouster's -x axis (camera x = Ouster +y, camera y = Ouster -z, camera z = Ouster -x), as
# on the real robot, slightly rolled so that a wrong inverse cannot pass by symmetry.
R_OUSTER_CAM = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]) @ Rotation.from_euler(
    "z", 4, degrees=True
).as_matrix()
T_OUSTER_CAM = np.eye(4)
T_OUSTER_CAM[:3, :3] = R_OUSTER_CAM
T_OUSTER_CAM[:3, 3] = [-0.13, 0.04, -0.17]
PIXEL_CLASSES = {7: "sky", 3: "grass", 4: "tree"}
# a point in front of the camera (camera frame) and where it must project
P_CAM = np.array([0.6, 0.3, 5.0])
UV_EXPECTED = np.array([FX * 0.6 / 5.0 + CX, FY * 0.3 / 5.0 + CY])


def pose_row(k: int) -> np.ndarray:
    """Row-major 3x4 T_world_ouster of scan k: driving along -x_ouster while yawing."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", 3.0 * k, degrees=True).as_matrix()
    T[:3, 3] = [-0.5 * k, 0.1 * k, 0.01 * k]
    return T[:3].ravel()


def image_name(idx: int) -> str:
    return f"frame{idx:06d}-{SEC}_{idx * 50:03d}"  # 50 ms per scan index -> 10 Hz LiDAR


def write_sequence(base: Path, seq: str = "00000", *, poses_rows: int | None = N_SCANS) -> Path:
    """A RELLIS-3D drive under ``base/Rellis-3D/<seq>`` with calibration in ``base/Rellis_3D``."""
    d = base / "Rellis-3D" / seq
    for sub in ("pylon_camera_node", "pylon_camera_node_label_id", "os1_cloud_node_kitti_bin",
                "os1_cloud_node_semantickitti_label_id"):  # fmt: skip
        (d / sub).mkdir(parents=True)
    rng = np.random.default_rng(0)
    cls = np.full((H, W), 3, np.uint8)  # grass below, sky above, a tree column, an unknown id
    cls[: H // 3] = 7
    cls[:, 40:44] = 4
    cls[0, 0] = 2
    for idx in IMAGE_IDX:
        img = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
        cv2.imwrite(str(d / "pylon_camera_node" / f"{image_name(idx)}.jpg"), img)
        cv2.imwrite(str(d / "pylon_camera_node_label_id" / f"{image_name(idx)}.png"), cls)
    for k in range(N_SCANS):
        n = 300
        pts = rng.normal(0, 5, (n, 4)).astype("<f4")
        pts[:, 3] = np.arange(n)  # intensity = record index, to check label alignment
        pts[::3, :3] = 0  # organised-scan "no return" records
        pts[1, :3] = (T_OUSTER_CAM @ np.r_[P_CAM, 1.0])[:3]
        pts.tofile(d / "os1_cloud_node_kitti_bin" / f"{k:06d}.bin")
        # class id = record index % 20 in the low 16 bits, an instance id above them
        lab = (np.arange(n, dtype=np.uint32) % 20) | (np.uint32(7) << 16)
        lab.astype("<u4").tofile(d / "os1_cloud_node_semantickitti_label_id" / f"{k:06d}.label")
    if poses_rows is not None:
        np.savetxt(d / "poses.txt", np.stack([pose_row(k) for k in range(poses_rows)]))
    c = base / "Rellis_3D" / seq
    c.mkdir(parents=True)
    (c / "camera_info.txt").write_text(f"{FX} {FY} {CX} {CY}\n")
    q = Rotation.from_matrix(R_OUSTER_CAM).as_quat()  # x, y, z, w
    t = T_OUSTER_CAM[:3, 3]
    tf = {"os1_cloud_node-pylon_camera_node": {
        "q": {"w": float(q[3]), "x": float(q[0]), "y": float(q[1]), "z": float(q[2])},
        "t": {"x": float(t[0]), "y": float(t[1]), "z": float(t[2])}}}  # fmt: skip
    (c / "transforms.yaml").write_text(yaml.safe_dump(tf))
    return d


def write_rellis_fixture(base: Path) -> Path:
    """A tiny RELLIS-3D root (sequence ``00000``, calibration in ``Rellis_3D/``); returns it."""
    write_sequence(base)
    return base


@pytest.fixture
def drive(tmp_path: Path) -> Path:
    write_sequence(tmp_path)
    return tmp_path


def test_frames_pair_images_with_scans_by_index(drive: Path):
    ds = RellisDataset(root=str(drive))
    assert ds.available_sequences() == ["00000"]
    seq = ds.load_sequence("00000")
    assert seq.frame_ids == ["000000", "000002", "000004", "000006"]  # image 10 has no scan
    assert seq.meta["images_without_scan"] == 1
    np.testing.assert_allclose(seq.timestamps, SEC + np.array([0.0, 0.1, 0.2, 0.3]))
    f = seq[2]
    assert f.frame_id == "000004" and f.index == 2 and f.image.shape == (H, W, 3)
    assert f.calib.image_size == (W, H) and f.calib.dist is None
    assert f.points.dtype == np.float32 and f.points.shape[1] == 4
    assert np.all(np.any(f.points[:, :3] != 0, axis=1))  # zero returns removed
    assert len(f.points) == 200  # 300 records, every third a zero return
    # labels stay aligned with the kept points: intensity holds the record index
    np.testing.assert_array_equal(f.point_classes, f.points[:, 3].astype(int) % 20)


def test_root_may_point_at_rellis_3d_folder_itself(drive: Path):
    seq = RellisDataset(root=str(drive / "Rellis-3D")).load_sequence("00000")
    assert len(seq) == 4


def test_calibration_inverse_and_lidar_frame(drive: Path):
    f = RellisDataset(root=str(drive)).load_sequence("00000")[1]
    i = int(np.flatnonzero(f.points[:, 3] == 1)[0])  # record 1 holds the point placed in view
    proj = project_points(f.points[i : i + 1], f.calib)
    assert proj.valid[0]
    np.testing.assert_allclose(proj.uv[0], UV_EXPECTED, atol=1e-3)
    np.testing.assert_allclose(f.calib.K, [[FX, 0, CX], [0, FY, CY], [0, 0, 1]])
    # trav's LiDAR frame is x forward: the point in front of the camera has x > 0
    assert f.points[i, 0] > 4.0
    # without the 180-degree turn the same point projects to the same pixel (x < 0 there)
    g = RellisDataset(root=str(drive), rotate_lidar_180=False).load_sequence("00000")[1]
    assert g.points[i, 0] < -4.0
    np.testing.assert_allclose(project_points(g.points[i : i + 1], g.calib).uv[0], UV_EXPECTED, atol=1e-3)


def test_poses_read_dense_trajectory_and_frame_pose(drive: Path):
    seq = RellisDataset(root=str(drive)).load_sequence("00000")
    assert seq.has_poses and seq.pose_valid.all()
    traj = seq.trajectory
    assert len(traj) == 7  # scans 0..6: from the first to the last imaged scan
    np.testing.assert_allclose(traj.times - SEC, np.arange(7) * 0.05, atol=1e-6)
    for k in range(7):
        want = np.vstack([pose_row(k).reshape(3, 4), [0, 0, 0, 1]]) @ R_OUSTER_TO_TRAV
        np.testing.assert_allclose(traj.poses[k], want, atol=1e-9)
    f = seq[1]  # scan 2
    np.testing.assert_allclose(f.pose, traj.poses[2], atol=1e-9)
    # the frame's own LiDAR-frame forward axis is the driving direction (-x of the Ouster)
    assert f.pose[:3, 0] @ (traj.poses[3][:3, 3] - traj.poses[2][:3, 3]) > 0
    sparse = RellisDataset(root=str(drive), dense_trajectory=False).load_sequence("00000")
    assert len(sparse.trajectory) == 4
    np.testing.assert_allclose(sparse.poses, seq.poses, atol=1e-9)


def test_gt_from_pixel_classes(drive: Path):
    f = RellisDataset(root=str(drive)).load_sequence("00000")[0]
    assert f.pixel_classes.dtype == np.int32
    assert f.gt.dtype == np.uint8 and f.gt.shape == (H, W)
    assert f.gt[H - 1, 0] == 1 and f.gt[0, 5] == 255 and f.gt[H - 1, 41] == 0  # grass, sky, tree
    assert f.gt[0, 0] == 255  # id 2 is not in the ontology
    f2 = RellisDataset(root=str(drive), traversable_classes=["tree"], ignore_classes=[]).load_sequence("00000")[0]
    assert f2.gt[H - 1, 0] == 0 and f2.gt[0, 5] == 0 and f2.gt[H - 1, 41] == 1
    with pytest.raises(ValueError, match="gravel"):
        RellisDataset(root=str(drive), traversable_classes=["gravel"])


def test_splits_and_sequence_override(drive: Path):
    write_sequence(drive, "00001")
    split = {"train": ["00000", "00002", "00003", "00004"], "test": ["00001"]}
    ds = RellisDataset(root=str(drive), split=split)
    assert ds.sequence_names("test") == ["00001"]
    assert ds.sequence_names("val") == split["train"]
    with pytest.raises(FileNotFoundError, match="00002"):
        ds.sequences("train")
    ov = RellisDataset(root=str(drive), split=split, sequences=["00000"])
    assert [s.name for s in ov.sequences("test")] == ["00000"]
    # bare numbers (YAML ints lose their leading zeros) name the 5-digit folders
    assert RellisDataset(root=str(drive), split={"test": [1]}, sequences=None).sequence_names("test") == ["00001"]
    assert RellisDataset(root=str(drive), sequences=[0]).sequence_names("train") == ["00000"]


def test_calibration_in_sequence_folder_or_calib_root(drive: Path, tmp_path_factory):
    seq_dir = drive / "Rellis-3D" / "00000"
    other = tmp_path_factory.mktemp("calib")
    shutil.move(str(drive / "Rellis_3D"), str(other / "Rellis_3D"))
    assert len(RellisDataset(root=str(drive), calib_root=str(other)).load_sequence("00000")) == 4
    assert len(RellisDataset(root=str(drive), calib_root=str(other / "Rellis_3D")).load_sequence("00000")) == 4
    for name in ("camera_info.txt", "transforms.yaml"):
        shutil.copy(other / "Rellis_3D" / "00000" / name, seq_dir / name)
    assert len(RellisDataset(root=str(drive)).load_sequence("00000")) == 4


def test_missing_calibration_lists_every_place_looked(drive: Path, tmp_path_factory):
    shutil.rmtree(drive / "Rellis_3D")
    cr = tmp_path_factory.mktemp("nocalib")
    with pytest.raises(DataError, match="camera_info.txt") as e:
        RellisDataset(root=str(drive), calib_root=str(cr)).load_sequence("00000")
    msg = str(e.value)
    for place in (drive / "Rellis-3D" / "00000", cr / "Rellis_3D" / "00000", cr / "00000",
                  drive / "Rellis_3D" / "00000"):  # fmt: skip
        assert str(place / "camera_info.txt") in msg


def test_without_poses_loads_without_trajectory(tmp_path: Path):
    write_sequence(tmp_path, poses_rows=None)
    seq = RellisDataset(root=str(tmp_path)).load_sequence("00000")
    assert not seq.has_poses and seq.trajectory is None and not seq.pose_valid.any()
    assert seq[0].pose is None and len(seq[0].points) == 200


def test_too_few_pose_rows_is_an_error(tmp_path: Path):
    write_sequence(tmp_path, poses_rows=3)
    with pytest.raises(DataError, match=r"poses.txt: 3 pose rows but scan index 6 needs at least 7"):
        RellisDataset(root=str(tmp_path)).load_sequence("00000")


def test_truncated_scan_names_the_file(drive: Path):
    p = drive / "Rellis-3D" / "00000" / "os1_cloud_node_kitti_bin" / "000002.bin"
    p.write_bytes(p.read_bytes()[:-5])
    seq = RellisDataset(root=str(drive)).load_sequence("00000")
    seq[0]
    with pytest.raises(DataError, match=r"000002\.bin.*not a whole number of 16-byte records.*truncated"):
        seq[1]


# -- the real sample frame ---------------------------------------------------------------
@pytest.fixture(scope="module")
def sample_frame():
    if not (SAMPLE / "Rellis-3D" / "00000").is_dir():
        pytest.skip(f"RELLIS-3D sample not found at {SAMPLE}")
    seq = RellisDataset(root=str(SAMPLE)).load_sequence("00000")
    return seq, seq[0]


def test_rellis_sample_loads(sample_frame):
    seq, f = sample_frame
    assert seq.frame_ids == ["000104"] and not seq.has_poses and f.pose is None
    assert f.timestamp == pytest.approx(1581624663.149)
    assert f.calib.image_size == (1920, 1200) and f.image.shape == (1200, 1920, 3)
    assert f.points.shape == (77708, 4) and f.point_classes.shape == (77708,)
    assert set(np.unique(f.gt)) <= {0, 1, 255}
    proj = project_points(f.points, f.calib)
    assert np.median(f.points[proj.valid, 0]) > 5.0  # the camera looks along +x (forward)


def test_rellis_sample_lidar_pixel_agreement(sample_frame):
    _, f = sample_frame
    # measured: 0.7725 of 7421 points with occlusion, 0.7726 of 7429 without
    frac, n = lidar_pixel_label_agreement(f, occlusion=True)
    assert n > 7000 and frac >= 0.75


def test_rellis_sample_non_inverted_transform_disagrees(sample_frame):
    _, f = sample_frame
    tf = yaml.safe_load((SAMPLE / "Rellis_3D" / "00000" / "transforms.yaml").read_text())
    node = tf["os1_cloud_node-pylon_camera_node"]
    M = quat_trans_to_matrix([node["q"][k] for k in "wxyz"], [node["t"][k] for k in "xyz"])
    wrong = dataclasses.replace(f, calib=dataclasses.replace(f.calib, T_cam_lidar=M @ R_OUSTER_TO_TRAV))
    frac, n = lidar_pixel_label_agreement(wrong, occlusion=True)
    assert n > 1000 and frac < 0.05  # measured: 0.0003 of 3171


def test_fingerprint_follows_the_frame_files_and_poses(drive: Path):
    import os

    seq = RellisDataset(root=str(drive)).load_sequence("00000")
    before = [seq.fingerprint(i) for i in range(len(seq))]
    os.utime(drive / "Rellis-3D" / "00000" / "os1_cloud_node_kitti_bin" / "000004.bin", ns=(1, 1))
    after = [seq.fingerprint(i) for i in range(len(seq))]
    assert [a != b for a, b in zip(before, after, strict=True)] == [False, False, True, False]
    (poses,) = drive.rglob("poses.txt")
    os.utime(poses, ns=(1, 1))
    assert all(a != b for a, b in zip(after, [seq.fingerprint(i) for i in range(len(seq))], strict=True))


def test_label_image_of_another_size_names_the_file(drive: Path):
    (lab,) = (drive / "Rellis-3D" / "00000" / "pylon_camera_node_label_id").glob(f"{image_name(4)}.png")
    cv2.imwrite(str(lab), np.zeros((H // 2, W // 2), np.uint8))
    seq = RellisDataset(root=str(drive)).load_sequence("00000")
    with pytest.raises(DataError, match=rf"{lab.name}.*label image is {W // 2}x{H // 2}"):
        seq[2]
