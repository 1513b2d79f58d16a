"""Round trips through ``trav.tools.import_bag``: bags written with rosbags' own writers from a
tiny deterministic drive (written here; the synthetic world is not needed), imported, read
back with the folder adapter and compared with the source drive; plus the clear errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

pytest.importorskip("rosbags")
from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from trav.datasets.folder import FolderDataset  # noqa: E402
from trav.tools.bag_messages import BagImportError  # noqa: E402
from trav.tools.import_bag import import_bag, main  # noqa: E402

W, H = 64, 48
K = np.array([[40.0, 0, 32], [0, 40.0, 24], [0, 0, 1]])
DIST = np.array([0.01, -0.002, 0.0, 0.0, 0.0])
T0 = 1_700_000_000.0  # epoch-like stamps: frames.txt must keep sub-microsecond digits
FRAME_DT, ODOM_DT = 0.2, 0.02  # frames at 5 Hz, odometry (and /tf) at 50 Hz
N_FRAMES = 6
INTENSITY_SCALE = 1 / 255


def make_T(xyz, rotvec=(0, 0, 0), R=None) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix() if R is None else R
    T[:3, 3] = xyz
    return T


T_BASE_LIDAR = make_T([0.2, 0.0, 0.8], [0, 0, 0.05])
T_BASE_CAMLINK = make_T([0.3, 0.05, 0.6])
# ROS camera_link (x fwd, y left, z up) -> *_optical_frame (x right, y down, z fwd)
T_CAMLINK_OPTICAL = make_T([0, 0, 0], R=np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float))
T_CAM_LIDAR = np.linalg.inv(T_BASE_CAMLINK @ T_CAMLINK_OPTICAL) @ T_BASE_LIDAR


def T_world_base(t: np.ndarray) -> np.ndarray:
    """(T, 4, 4) a smooth drive: 1 m/s forward while turning at 0.3 rad/s, with a small pitch."""
    s = np.asarray(t) - T0
    yaw, pitch = 0.3 * s, 0.05 * np.sin(s)
    out = np.tile(np.eye(4), (len(s), 1, 1))
    out[:, :3, :3] = Rotation.from_euler("zy", np.stack([yaw, pitch], 1)).as_matrix()
    out[:, 0, 3] = np.sin(yaw) / 0.3
    out[:, 1, 3] = (1 - np.cos(yaw)) / 0.3
    out[:, 2, 3] = 0.1 * s
    return out


def rot_err(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(A[..., :3, :3] @ np.swapaxes(B[..., :3, :3], -1, -2)).magnitude()


class Scene:
    """The source drive: per frame an image, a cloud (LiDAR frame) and its stamps."""

    def __init__(self, seed: int = 0, cam_offset: float = 0.01):
        rng = np.random.default_rng(seed)
        self.t_cloud = T0 + FRAME_DT * np.arange(N_FRAMES)
        # camera at 10 Hz: every other image pairs with a cloud, 10 ms after it
        self.t_image = T0 + cam_offset + 0.1 * np.arange(2 * N_FRAMES)
        self.images = rng.integers(0, 256, (len(self.t_image), H, W, 3), dtype=np.uint8)
        self.clouds = []
        for _ in range(N_FRAMES):
            n = int(rng.integers(200, 300))
            p = np.stack([rng.uniform(2, 10, n), rng.uniform(-3, 3, n), np.full(n, -0.8),
                          rng.uniform(0, 255, n)], 1).astype(np.float32)
            p[:, 2] += (np.abs(p[:, 0] - 5) < 0.5) * 0.4  # a box 0.4 m high
            self.clouds.append(p)
        # odometry starts after the first frame: that frame gets no pose
        self.t_odom = np.arange(T0 + 0.1, T0 + FRAME_DT * N_FRAMES + 0.3, ODOM_DT)


def stamp(ts, t: float):
    ns = int(round(t * 1e9))
    return ts.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


class BagWriter:
    """rosbags' writer for ROS 1 (``.bag``) or ROS 2 (sqlite3 folder), with message builders."""

    def __init__(self, path: Path, ros: int):
        self.ros = ros
        if ros == 1:
            self.ts = get_typestore(Stores.ROS1_NOETIC)  # noetic's store lacks tf2_msgs
            self.ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
            self.w = Writer1(path)
        else:
            self.ts = get_typestore(Stores.ROS2_HUMBLE)
            self.w = Writer2(path, version=9)
        self.T = self.ts.types
        self.conns: dict[str, object] = {}

    def __enter__(self):
        self.w.open()
        return self

    def __exit__(self, *exc):
        self.w.close()

    def header(self, t: float, frame: str):
        extra = {"seq": 0} if self.ros == 1 else {}
        return self.T["std_msgs/msg/Header"](**extra, stamp=stamp(self.ts, t), frame_id=frame)

    def write(self, topic: str, msg, t: float) -> None:
        typ = msg.__msgtype__
        if topic not in self.conns:
            self.conns[topic] = self.w.add_connection(topic, typ, typestore=self.ts)
        ser = self.ts.serialize_ros1 if self.ros == 1 else self.ts.serialize_cdr
        self.w.write(self.conns[topic], int(round(t * 1e9)), ser(msg, typ))

    def image(self, t, rgb, encoding="bgr8", frame="camera_optical"):
        arr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR) if encoding == "bgr8" else rgb
        return self.T["sensor_msgs/msg/Image"](header=self.header(t, frame), height=H, width=W, encoding=encoding,
                                               is_bigendian=0, step=W * 3, data=arr.reshape(-1).copy())

    def compressed(self, t, rgb, frame="camera_optical"):
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        return self.T["sensor_msgs/msg/CompressedImage"](header=self.header(t, frame), format="jpeg",
                                                         data=buf.reshape(-1))

    def cloud(self, t, pts, frame="velodyne", names=("x", "y", "z", "intensity")):
        # Velodyne-like layout: x y z, 4 pad bytes, intensity, ring (uint16), 2 pad: 24-byte points
        n = len(pts)
        rec = np.zeros(n, dtype=np.dtype({"names": ["x", "y", "z", "i", "ring"], "formats": ["<f4"] * 4 + ["<u2"],
                                          "offsets": [0, 4, 8, 16, 20], "itemsize": 24}))
        rec["x"], rec["y"], rec["z"], rec["i"] = pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 3]
        PF = self.T["sensor_msgs/msg/PointField"]
        fields = [PF(name=nm, offset=o, datatype=7, count=1) for nm, o in zip(names, (0, 4, 8, 16), strict=True)]
        fields.append(PF(name="ring", offset=20, datatype=4, count=1))
        return self.T["sensor_msgs/msg/PointCloud2"](header=self.header(t, frame), height=1, width=n, fields=fields,
                                                     is_bigendian=False, point_step=24, row_step=24 * n,
                                                     data=rec.view(np.uint8).copy(), is_dense=False)

    def _transform(self, T):
        q = Rotation.from_matrix(T[:3, :3]).as_quat()
        return self.T["geometry_msgs/msg/Transform"](
            translation=self.T["geometry_msgs/msg/Vector3"](x=T[0, 3], y=T[1, 3], z=T[2, 3]),
            rotation=self.T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))

    def tf(self, t, edges):
        TS = self.T["geometry_msgs/msg/TransformStamped"]
        return self.T["tf2_msgs/msg/TFMessage"](transforms=[
            TS(header=self.header(t, parent), child_frame_id=child, transform=self._transform(T))
            for parent, child, T in edges])

    def odometry(self, t, T, world="odom", base="base_link"):
        g, q = self.T, Rotation.from_matrix(T[:3, :3]).as_quat()
        pose = g["geometry_msgs/msg/Pose"](position=g["geometry_msgs/msg/Point"](x=T[0, 3], y=T[1, 3], z=T[2, 3]),
                                           orientation=g["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))
        zero = g["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        return g["nav_msgs/msg/Odometry"](
            header=self.header(t, world), child_frame_id=base,
            pose=g["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=g["geometry_msgs/msg/TwistWithCovariance"](twist=g["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
                                                             covariance=np.zeros(36)))

    def camera_info(self, t, frame="camera_optical"):
        u = self.ros == 1  # ROS 1 CameraInfo spells D K R P in capitals
        P = np.hstack([K, np.zeros((3, 1))]).ravel()
        mats = {("D" if u else "d"): DIST.copy(), ("K" if u else "k"): K.ravel().copy(),
                ("R" if u else "r"): np.eye(3).ravel(), ("P" if u else "p"): P}
        roi = self.T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        return self.T["sensor_msgs/msg/CameraInfo"](header=self.header(t, frame), height=H, width=W,
                                                    distortion_model="plumb_bob", **mats, binning_x=0,
                                                    binning_y=0, roi=roi)


def write_bag(path: Path, scene: Scene, ros: int, *, compressed=False, skip=(), image_as_string=False,
              cloud_names=("x", "y", "z", "intensity"), odom_offset=0.0, with_tf=False) -> Path:
    """Write ``scene`` as a bag with /camera/image, /camera/info, /lidar, /odom, /tf_static
    (and /tf when ``with_tf``); ``skip`` leaves topics out."""
    with BagWriter(path, ros) as b:
        static = [("base_link", "velodyne", T_BASE_LIDAR), ("base_link", "camera_link", T_BASE_CAMLINK),
                  ("camera_link", "camera_optical", T_CAMLINK_OPTICAL)]
        if "/tf_static" not in skip:
            b.write("/tf_static", b.tf(scene.t_odom[0] - 1, static), T0 - 1)
        if "/camera/info" not in skip:
            b.write("/camera/info", b.camera_info(T0), T0)
        events = [(t, "img", k) for k, t in enumerate(scene.t_image)] + [(t, "cld", k) for k, t in enumerate(scene.t_cloud)]
        events += [(t, "odom", k) for k, t in enumerate(scene.t_odom)]
        poses = T_world_base(scene.t_odom)
        String = b.T["std_msgs/msg/String"]
        for t, kind, k in sorted(events):
            if kind == "img" and "/camera/image" not in skip:
                msg = (String(data="not an image") if image_as_string else
                       b.compressed(t, scene.images[k]) if compressed else b.image(t, scene.images[k]))
                b.write("/camera/image", msg, t)
            elif kind == "cld" and "/lidar" not in skip:
                b.write("/lidar", b.cloud(t, scene.clouds[k], names=cloud_names), t)
            elif kind == "odom":
                b.write("/odom", b.odometry(t + odom_offset, poses[k]), t)
                if with_tf:
                    b.write("/tf", b.tf(t, [("odom", "base_link", poses[k])]), t)
    return path


IMPORT_ARGS = dict(image_topic="/camera/image", cloud_topic="/lidar", odom_topic="/odom",
                   camera_info_topic="/camera/info", intensity_scale=INTENSITY_SCALE, progress=False)


def check_round_trip(root: Path, scene: Scene, *, compressed: bool, seq: str = "drive") -> None:
    ds = FolderDataset(root=str(root))
    assert ds.available_sequences() == [seq]
    s = ds.load_sequence(seq)
    # frames: each cloud paired with the image 10 ms after it (images 0, 2, 4, ...)
    assert len(s) == N_FRAMES
    np.testing.assert_allclose(s.timestamps, scene.t_cloud, atol=1e-6)
    for i in range(N_FRAMES):
        f = s[i]
        src = scene.clouds[i].copy()
        src[:, 3] *= INTENSITY_SCALE
        np.testing.assert_allclose(f.points, src, rtol=1e-6, atol=1e-6)
        if compressed:  # the jpeg is stored as recorded, byte for byte
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(scene.images[2 * i], cv2.COLOR_RGB2BGR))
            assert (root / seq / "images" / f"{f.frame_id}.jpg").read_bytes() == buf.tobytes()
        else:
            np.testing.assert_array_equal(f.image, scene.images[2 * i])
    # calibration
    np.testing.assert_allclose(s.calib.K, K)
    np.testing.assert_allclose(s.calib.dist, DIST)
    assert s.calib.image_size == (W, H)
    np.testing.assert_allclose(s.calib.T_cam_lidar, T_CAM_LIDAR, atol=1e-9)
    # poses: the trajectory at the odometry's rate; frame 0 is before the odometry starts
    assert len(s.trajectory) == len(scene.t_odom)
    assert s.pose_valid.tolist() == [False] + [True] * (N_FRAMES - 1)
    truth = T_world_base(scene.t_cloud) @ T_BASE_LIDAR
    v = s.pose_valid
    assert np.abs(s.poses[v, :3, 3] - truth[v, :3, 3]).max() < 1e-3
    assert rot_err(s.poses[v], truth[v]).max() < 1e-3
    assert s[0].pose is None and s[1].pose is not None
    # footprints come from the dense trajectory: 10 odometry poses between two frames
    fut = s.future_poses(1, 10)
    assert len(fut) == 11 and np.all(np.diff(fut[:, 0, 3]) > 0)
    j = int(np.searchsorted(scene.t_odom, scene.t_cloud[1] + 1e-6))  # first odometry pose after frame 1
    np.testing.assert_allclose(fut[1:], (T_world_base(scene.t_odom) @ T_BASE_LIDAR)[j : j + 10], atol=1e-6)


@pytest.mark.parametrize("ros,compressed", [(1, False), (2, True)])
def test_round_trip(tmp_path, ros, compressed):
    scene = Scene()
    bag = write_bag(tmp_path / ("drive.bag" if ros == 1 else "drive"), scene, ros, compressed=compressed)
    report = import_bag([bag], tmp_path / "root", **IMPORT_ARGS)
    assert report.frames == N_FRAMES and report.frames_without_pose == 1
    assert report.dropped["images not paired with a cloud"] == N_FRAMES
    assert abs(report.pose_rate_hz - 1 / ODOM_DT) < 0.5
    assert report.lidar_frame == "velodyne" and report.camera_frame == "camera_optical"
    check_round_trip(tmp_path / "root", scene, compressed=compressed)


def test_tf_pose_source_and_cli(tmp_path, capsys):
    """Poses from /tf (odom -> base_link) through the CLI give the same drive."""
    scene = Scene(seed=1)
    bag = write_bag(tmp_path / "drive.bag", scene, 1, with_tf=True)
    rc = main([str(bag), str(tmp_path / "root"), "--image-topic", "/camera/image", "--cloud-topic", "/lidar",
               "--tf-frames", "odom", "base_link", "--camera-info-topic", "/camera/info",
               "--extrinsic-frames", "camera_optical", "velodyne", "--intensity-scale", str(INTENSITY_SCALE),
               "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    assert "wrote 6 frames" in capsys.readouterr().out
    check_round_trip(tmp_path / "root", scene, compressed=False)


def test_extrinsic_and_intrinsics_yaml(tmp_path):
    """Calibration from YAML files: no CameraInfo, the LiDAR frame = base_link (clouds moved)."""
    import yaml

    scene = Scene(seed=2)
    bag = write_bag(tmp_path / "drive", scene, 2, skip=("/camera/info",))
    (tmp_path / "ost.yaml").write_text(yaml.safe_dump({
        "image_width": W, "image_height": H, "camera_matrix": {"rows": 3, "cols": 3, "data": K.ravel().tolist()},
        "distortion_model": "plumb_bob", "distortion_coefficients": {"rows": 1, "cols": 5, "data": [0.0] * 5}}))
    T_cam_base = T_CAM_LIDAR @ np.linalg.inv(T_BASE_LIDAR)
    (tmp_path / "ext.yaml").write_text(yaml.safe_dump({"T_lidar_cam": np.linalg.inv(T_cam_base).tolist()}))
    args = {**IMPORT_ARGS, "camera_info_topic": None}
    import_bag([bag], tmp_path / "root", **args, intrinsics=tmp_path / "ost.yaml", extrinsic=tmp_path / "ext.yaml",
               extrinsic_frames=None, sequence="s")
    s = FolderDataset(root=str(tmp_path / "root")).load_sequence("s")
    assert s.calib.dist is None
    np.testing.assert_allclose(s.calib.T_cam_lidar, T_cam_base, atol=1e-9)
    # --extrinsic-frames picks the LiDAR frame; here the default keeps the cloud's own frame
    np.testing.assert_allclose(s[1].points[:, :3], scene.clouds[1][:, :3], atol=1e-5)
    # the same import with base_link as the LiDAR frame: points are moved into it
    import_bag([bag], tmp_path / "root2", **IMPORT_ARGS | {"camera_info_topic": None},
               intrinsics=tmp_path / "ost.yaml", extrinsic_frames=("camera_optical", "base_link"), sequence="s")
    s2 = FolderDataset(root=str(tmp_path / "root2")).load_sequence("s")
    moved = scene.clouds[1][:, :3].astype(np.float64) @ T_BASE_LIDAR[:3, :3].T + T_BASE_LIDAR[:3, 3]
    np.testing.assert_allclose(s2[1].points[:, :3], moved, atol=1e-5)
    np.testing.assert_allclose(s2.calib.T_cam_lidar, T_cam_base, atol=1e-9)
    np.testing.assert_allclose(s2.poses[1], T_world_base(scene.t_cloud[1:2])[0], atol=1e-3)


def test_bag_without_tf_static_needs_yaml_calibration(tmp_path):
    import yaml

    scene = Scene(seed=4)
    bag = write_bag(tmp_path / "drive.bag", scene, 1, skip=("/tf_static",))
    (tmp_path / "ext.yaml").write_text(yaml.safe_dump({"T_cam_lidar": T_CAM_LIDAR.tolist()}))
    (tmp_path / "bl.yaml").write_text(yaml.safe_dump({"T_base_lidar": T_BASE_LIDAR[:3].tolist()}))
    with pytest.raises(BagImportError, match=r"no chain of transforms from 'velodyne' to 'camera_optical'.*none"):
        import_bag([bag], tmp_path / "r0", **IMPORT_ARGS)
    with pytest.raises(BagImportError, match=r"base 'base_link' -> LiDAR 'velodyne'.*--base-lidar"):
        import_bag([bag], tmp_path / "r1", **IMPORT_ARGS, extrinsic=tmp_path / "ext.yaml")
    import_bag([bag], tmp_path / "root", **IMPORT_ARGS, extrinsic=tmp_path / "ext.yaml",
               base_lidar=tmp_path / "bl.yaml", sequence="drive")
    check_round_trip(tmp_path / "root", scene, compressed=False)


def test_inspect_on_imported_drive(tmp_path):
    from hydra import compose, initialize_config_dir

    import trav.run

    scene = Scene(seed=3)
    bag = write_bag(tmp_path / "drive.bag", scene, 1)
    import_bag([bag], tmp_path / "root", **IMPORT_ARGS)
    with initialize_config_dir(config_dir=str(trav.run.CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["dataset=folder", f"dataset.root={tmp_path / 'root'}",
                                           "stages=[inspect]", "inspect.num_frames=1"])
    metrics = trav.run.run(cfg, tmp_path / "out")
    assert metrics["data/frames"] == N_FRAMES and metrics["data/frames_with_pose"] == N_FRAMES - 1
    assert metrics["data/points_in_view"] > 0
    assert list((tmp_path / "out" / "figures").glob("inspect_*.png"))


@pytest.mark.parametrize("ros", [1, 2])
@pytest.mark.parametrize("case,match", [
    ("missing_topic", r"point cloud topic '/lidar' is not in the bag; its topics are:\n.*/camera/image"),
    ("unknown_type", r"image topic '/camera/image' carries std_msgs/msg/String, expected"),
    ("no_xyz", r"/lidar: PointCloud2 has no x/y/z field"),
    ("image_clock", r"no cloud has a matching image within --tolerance .* clocks never overlap"),
    ("odom_clock", r"no frame lies inside the time span of the poses from /odom.*never overlap"),
])
def test_errors(tmp_path, ros, case, match):
    scene = Scene(cam_offset=500.0 if case == "image_clock" else 0.01)
    kw = {"missing_topic": dict(skip=("/lidar",)), "unknown_type": dict(image_as_string=True),
          "no_xyz": dict(cloud_names=("a", "b", "c", "intensity")), "odom_clock": dict(odom_offset=-1000.0)}
    bag = write_bag(tmp_path / ("d.bag" if ros == 1 else "d"), scene, ros, **kw.get(case, {}))
    with pytest.raises(BagImportError, match=match):
        import_bag([bag], tmp_path / "root", **IMPORT_ARGS)
    assert not (tmp_path / "root" / "d" / "frames.txt").exists()


def test_cli_reports_errors_and_refuses_overwrite(tmp_path, capsys):
    scene = Scene()
    bag = write_bag(tmp_path / "d.bag", scene, 1)
    args = [str(bag), str(tmp_path / "root"), "--image-topic", "/camera/image", "--cloud-topic", "/nope",
            "--odom-topic", "/odom", "--camera-info-topic", "/camera/info", "--no-progress"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err.startswith("trav: error: ") and "'/nope' is not in the bag" in err and len(err.splitlines()) == 1
    args[args.index("/nope")] = "/lidar"
    assert main(args) == 0
    assert main(args) == 1 and "--overwrite" in capsys.readouterr().err
    assert main(args + ["--overwrite"]) == 0


@pytest.mark.parametrize("ros", [1, 2])
def test_truncated_or_malformed_bag_is_one_line(tmp_path, capsys, ros):
    """A ROS 1 bag cut mid-file, a ROS 2 database with garbage in it: one line naming the bag."""
    scene = Scene()
    bag = write_bag(tmp_path / ("d.bag" if ros == 1 else "d"), scene, ros)
    if ros == 1:
        data = bag.read_bytes()
        bag.write_bytes(data[: len(data) // 2])
    else:
        db = next(bag.glob("*.db3"))
        db.write_bytes(b"SQLite format 3\x00" + b"\xff" * 4096)
    args = [str(bag), str(tmp_path / "root"), "--image-topic", "/camera/image", "--cloud-topic", "/lidar",
            "--odom-topic", "/odom", "--camera-info-topic", "/camera/info", "--no-progress"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith(f"trav: error: {bag}"), err
    assert "Traceback" not in err


def test_bag_without_tf_static_names_the_extrinsic_option(tmp_path, capsys):
    scene = Scene(seed=4)
    bag = write_bag(tmp_path / "drive.bag", scene, 1, skip=("/tf_static",))
    args = [str(bag), str(tmp_path / "root"), "--image-topic", "/camera/image", "--cloud-topic", "/lidar",
            "--odom-topic", "/odom", "--camera-info-topic", "/camera/info", "--no-progress"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "no chain of transforms from 'velodyne' to 'camera_optical'" in err and "pass --extrinsic YAML" in err


def test_pointcloud2_organised_padded_big_endian():
    """An organised 2x3 cloud, big-endian float64 coordinates, rows padded to 84 bytes, no
    intensity field, one NaN point and one zero point (both dropped)."""
    from types import SimpleNamespace as NS

    from trav.tools.bag_messages import pointcloud2_to_points

    pts = np.arange(18, dtype=np.float64).reshape(6, 3) + 1
    pts[1] = np.nan
    pts[4] = 0.0
    rows = pts.astype(">f8").reshape(2, 9).view(np.uint8)  # (2, 72): 3 points of 24 bytes per row
    data = np.concatenate([rows, np.full((2, 12), 7, np.uint8)], axis=1)  # 72 bytes of points + 12 pad per row
    fields = [NS(name=n, offset=8 * k, datatype=8, count=1) for k, n in enumerate("xyz")]
    msg = NS(fields=fields, is_bigendian=True, point_step=24, row_step=84, width=3, height=2, data=data.ravel())
    out = pointcloud2_to_points(msg, "/c")
    keep = [0, 2, 3, 5]
    np.testing.assert_array_equal(out[:, :3], pts[keep].astype(np.float32))
    np.testing.assert_array_equal(out[:, 3], 0.0)
    short = NS(**{**vars(msg), "data": data.ravel()[:100]})
    with pytest.raises(BagImportError, match="too few"):
        pointcloud2_to_points(short, "/c")


def test_raw_image_step_padding_and_encodings():
    from types import SimpleNamespace as NS

    from trav.tools.bag_messages import image_to_rgb

    rng = np.random.default_rng(0)
    gray = rng.integers(0, 256, (5, 7), dtype=np.uint8)
    padded = np.concatenate([gray, np.zeros((5, 3), np.uint8)], axis=1)  # step 10 > width 7
    out = image_to_rgb(NS(encoding="mono8", height=5, width=7, step=10, data=padded.ravel()), "/i")
    np.testing.assert_array_equal(out, np.repeat(gray[..., None], 3, axis=2))
    rgba = rng.integers(0, 256, (5, 7, 4), dtype=np.uint8)
    out = image_to_rgb(NS(encoding="bgra8", height=5, width=7, step=28, data=rgba.ravel()), "/i")
    np.testing.assert_array_equal(out, rgba[..., 2::-1])
    with pytest.raises(BagImportError, match="encoding '16UC1' is not supported"):
        image_to_rgb(NS(encoding="16UC1", height=5, width=7, step=14, data=np.zeros(70, np.uint8)), "/i")


def test_tf_tree_chain_of_two_moving_edges():
    """map -> odom (slow, 5 Hz) -> base_link (fast, 50 Hz) -> velodyne (static): the chain's
    poses come at the fast edge's stamps inside both spans."""
    from types import SimpleNamespace as NS

    from trav.tools.tf_tree import TfTree

    def tr(t, parent, child, T):
        q = Rotation.from_matrix(T[:3, :3]).as_quat()
        ns = int(round(t * 1e9))
        return NS(header=NS(stamp=NS(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=parent), child_frame_id=child,
                  transform=NS(translation=NS(x=T[0, 3], y=T[1, 3], z=T[2, 3]), rotation=NS(x=q[0], y=q[1], z=q[2], w=q[3])))

    tree = TfTree()
    tree.add_message(NS(transforms=[tr(0, "base_link", "/velodyne", T_BASE_LIDAR)]), static=True)
    t_slow, t_fast = np.arange(0, 2.01, 0.2), np.arange(0.5, 3.0, 0.02)
    drift = lambda t: make_T([0.1 * t, 0, 0], [0, 0, 0.01 * t])  # noqa: E731
    for t in t_slow:
        tree.add_message(NS(transforms=[tr(t, "map", "odom", drift(t))]), static=False)
    base = T_world_base(T0 + t_fast)
    for t, T in zip(t_fast, base, strict=True):
        tree.add_message(NS(transforms=[tr(t, "odom", "base_link", T)]), static=False)
    traj = tree.trajectory("map", "velodyne")
    assert traj.times[0] >= 0.5 - 1e-9 and traj.times[-1] <= 2.0 + 1e-9 and len(traj) > 60
    k = 20
    i = int(np.argmin(np.abs(t_fast - traj.times[k])))
    want = drift(traj.times[k]) @ base[i] @ T_BASE_LIDAR
    np.testing.assert_allclose(traj.poses[k], want, atol=1e-6)
    np.testing.assert_allclose(tree.static_transform("velodyne", "base_link"), np.linalg.inv(T_BASE_LIDAR), atol=1e-12)
    with pytest.raises(BagImportError, match="no chain of transforms from 'camera' to 'map'"):
        tree.static_transform("map", "camera")


def test_frame_with_empty_cloud_is_dropped_and_reported(tmp_path):
    scene = Scene(seed=5)
    scene.clouds[3][:, :3] = np.nan  # a scan with no return at all
    bag = write_bag(tmp_path / "drive", scene, 2)
    report = import_bag([bag], tmp_path / "root", **IMPORT_ARGS)
    assert report.frames == N_FRAMES - 1 and report.dropped["frames whose cloud had no valid point"] == 1
    s = FolderDataset(root=str(tmp_path / "root")).load_sequence("drive")
    assert s.frame_ids == ["000000", "000001", "000002", "000004", "000005"]
    assert not list((tmp_path / "root" / "drive" / "images").glob("000003.*"))
    np.testing.assert_array_equal(s[3].image, scene.images[8])


def test_base_frame_writes_T_base_lidar(tmp_path):
    """``--base-frame``: T_base_lidar from /tf_static goes into calib.yaml (geometry then runs in
    the robot's base frame); without it the calibration has none."""
    scene = Scene(seed=3)
    bag = write_bag(tmp_path / "drive.bag", scene, 1)
    import_bag([bag], tmp_path / "root", **IMPORT_ARGS, base_frame="base_link", sequence="b")
    import_bag([bag], tmp_path / "root", **IMPORT_ARGS, sequence="n")
    ds = FolderDataset(root=str(tmp_path / "root"))
    based = ds.load_sequence("b")
    np.testing.assert_allclose(based.calib.T_base_lidar, T_BASE_LIDAR, atol=1e-9)
    assert ds.load_sequence("n").calib.T_base_lidar is None
    # the poses are the same either way (the odometry's child frame is base_link)
    np.testing.assert_allclose(based.poses, ds.load_sequence("n").poses, atol=1e-9)
