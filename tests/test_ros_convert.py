"""trav.ros.convert on real ROS 2 message classes (no middleware): PointCloud2 layouts a driver
sends, images in and out, the OccupancyGrid layout, odometry; and the map's grading."""

from __future__ import annotations

import numpy as np
import pytest

from trav.deploy.costmap import occupancy_values


def test_occupancy_grading_is_graded_with_unknown_minus_one():
    trav = np.array([[1.0, 0.0, np.nan], [0.5, 0.254, 0.996]])
    np.testing.assert_array_equal(occupancy_values(trav), [[0, 100, -1], [50, 75, 0]])
    assert occupancy_values(trav).dtype == np.int8


@pytest.fixture(scope="module")
def C():
    pytest.importorskip("sensor_msgs", reason="the message classes come with pip install -e '.[ros]'")
    from trav.ros import convert

    return convert


def _cloud_msg(rec: np.ndarray, fields: list[tuple[str, int, int]], height: int, width: int, big: bool):
    from sensor_msgs.msg import PointCloud2, PointField

    from trav.ros.convert import _bytes

    return PointCloud2(height=height, width=width, is_bigendian=big, point_step=rec.dtype.itemsize,
                       row_step=rec.dtype.itemsize * width, is_dense=False, data=_bytes(rec.view(np.uint8)),
                       fields=[PointField(name=n, offset=o, datatype=d, count=1) for n, o, d in fields])


@pytest.mark.parametrize("big", [False, True])
def test_an_organised_cloud_with_extra_fields_padding_and_nans(C, big):
    """An Ouster-like layout: intensity first, then a uint16 ring, x y z (float64 z), padding."""
    e = ">" if big else "<"
    dt = np.dtype({"names": ["intensity", "ring", "x", "y", "z"],
                   "formats": [e + "f4", e + "u2", e + "f4", e + "f4", e + "f8"],
                   "offsets": [0, 4, 8, 12, 16], "itemsize": 32})
    H, W = 4, 6
    rng = np.random.default_rng(1)
    rec = np.zeros(H * W, dt)
    xyz = rng.uniform(-10, 10, (H * W, 3))
    xyz[[3, 7, 20]] = np.nan  # no returns
    rec["x"], rec["y"], rec["z"] = xyz.T
    rec["intensity"] = rng.uniform(0, 100, H * W)
    rec["ring"] = np.repeat(np.arange(H), W)
    fields = [("intensity", 0, 7), ("ring", 4, 4), ("x", 8, 7), ("y", 12, 7), ("z", 16, 8)]
    pts = C.decode_cloud(_cloud_msg(rec, fields, H, W, big), "/lidar/points")
    keep = np.isfinite(xyz).all(1)
    assert pts.shape == (keep.sum(), 4) and pts.dtype == np.float32
    np.testing.assert_allclose(pts[:, :3], xyz[keep].astype(np.float32))
    np.testing.assert_allclose(pts[:, 3], rec["intensity"][keep])


def test_a_cloud_without_xyz_names_the_topic(C):
    from trav.tools.bag_messages import BagImportError

    dt = np.dtype([("a", "<f4"), ("b", "<f4")])
    with pytest.raises(BagImportError, match="/cloud: PointCloud2 has no x/y/z"):
        C.decode_cloud(_cloud_msg(np.zeros(3, dt), [("a", 0, 7), ("b", 4, 7)], 1, 3, False), "/cloud")


def test_the_output_cloud_round_trips(C):
    pts = np.random.default_rng(2).uniform(-5, 5, (50, 4)).astype(np.float32)
    prob = np.linspace(0, 1, 50, dtype=np.float32)
    prob[::7] = np.nan
    msg = C.cloud({"x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2], "intensity": pts[:, 3], "traversability": prob},
                  C.header(1.5, "lidar"))
    np.testing.assert_array_equal(C.decode_cloud(msg, "t"), pts)
    got = np.frombuffer(bytes(msg.data), "<f4").reshape(50, 5)[:, 4]
    np.testing.assert_array_equal(got, prob)
    assert msg.header.frame_id == "lidar" and (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_000)


@pytest.mark.parametrize("kind", ["rgb8", "bgr8", "png", "jpeg"])
def test_images_in_and_out(C, kind):
    rgb = np.random.default_rng(3).integers(0, 255, (12, 20, 3), dtype=np.uint8)
    hdr = C.header(2.0, "camera")
    if kind in ("png", "jpeg"):
        msg = C.compressed_image(rgb, hdr, kind)
    else:
        msg = C.rgb_image(rgb if kind == "rgb8" else rgb[..., ::-1].copy(), hdr)
        msg.encoding = kind
    out = C.decode_image(msg, "/camera/image")
    assert out.shape == rgb.shape and out.dtype == np.uint8
    if kind != "jpeg":
        np.testing.assert_array_equal(out, rgb)


def test_the_probability_image_and_the_grid_layout(C):
    prob = np.random.default_rng(4).uniform(0, 1, (6, 9)).astype(np.float32)
    msg = C.prob_image(prob, C.header(0.0, "camera"))
    assert (msg.encoding, msg.step) == ("32FC1", 36)
    np.testing.assert_array_equal(np.frombuffer(bytes(msg.data), "<f4").reshape(6, 9), prob)
    values = np.arange(12, dtype=np.int8).reshape(3, 4)  # row i = y, column j = x
    g = C.occupancy_grid(values, (-1.5, 2.0), 0.1, C.header(3.0, "odom"))
    assert (g.info.width, g.info.height, g.info.origin.position.x, g.info.origin.position.y) == (4, 3, -1.5, 2.0)
    assert list(g.data)[:4] == [0, 1, 2, 3]  # the first row of data: the lowest y, x increasing


def test_odometry_round_trips(C):
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("zyx", [0.4, 0.1, -0.2]).as_matrix()
    T[:3, 3] = [1.0, -2.0, 0.5]
    msg = C.odometry(T, C.header(5.0, "odom"), "base_link")
    assert msg.child_frame_id == "base_link"
    np.testing.assert_allclose(C.odometry_pose(msg), T, atol=1e-12)


def test_calibration_from_camera_info_and_extrinsic_parameters(C):
    from sensor_msgs.msg import CameraInfo

    from trav.errors import ConfigError
    from trav.ros import params

    T_cl = [0, -1, 0, 0, 0, 0, -1, 0.2, 1, 0, 0, 0, 0, 0, 0, 1]
    T_bl = [1, 0, 0, 0.1, 0, 1, 0, 0, 0, 0, 1, 1.0, 0, 0, 0, 1]
    info = CameraInfo(width=64, height=48, distortion_model="plumb_bob", d=[0.1, 0.0, 0.0, 0.0, 0.0],
                      k=[40.0, 0, 32, 0, 40.0, 24, 0, 0, 1])
    v = {**params.defaults(), "camera_info_topic": "/camera/camera_info", "T_cam_lidar": T_cl, "T_base_lidar": T_bl}
    calib = params.load_calib(v, info)
    assert calib.image_size == (64, 48) and calib.K[0, 0] == 40.0 and calib.dist[0] == pytest.approx(0.1)
    np.testing.assert_array_equal(calib.T_cam_lidar, np.reshape(T_cl, (4, 4)))
    np.testing.assert_array_equal(calib.T_base_lidar, np.reshape(T_bl, (4, 4)))
    with pytest.raises(ConfigError, match="parameter T_cam_lidar: not set"):
        params.load_calib({**v, "T_cam_lidar": []}, info)
    with pytest.raises(ConfigError, match="parameter T_base_lidar: 3 numbers, expected 16"):
        params.load_calib({**v, "T_base_lidar": [1.0, 2.0, 3.0]}, info)
    with pytest.raises(ConfigError, match="parameter calib: not set"):
        params.load_calib({**v, "camera_info_topic": ""})
