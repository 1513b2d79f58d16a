"""ROS 2 messages <-> numpy, for the node and the player.

Decoding reuses the bag importer's decoders (:mod:`trav.tools.bag_messages`: images by
encoding, ``PointCloud2`` through a numpy structured dtype built from its fields, so any field
order, extra fields, ``point_step`` padding, organised clouds with NaN no-returns and the
big-endian flag work); a message it cannot use raises
:class:`~trav.tools.bag_messages.BagImportError` naming the topic and the problem. Encoding
builds the ``sensor_msgs`` / ``nav_msgs`` classes of the ROS 2 wheels (or a distribution's
own packages): imported here, but no rclpy.

Frames (REP 103): a ``PointCloud2`` in its ``header.frame_id`` (the LiDAR frame, x forward,
y left, z up); ``nav_msgs/Odometry`` gives ``T_odom_child`` (``header.frame_id`` <-
``child_frame_id``); an ``OccupancyGrid``'s ``data`` is row-major from the cell at
``info.origin`` (row = y, column = x), the layout of
:class:`~trav.deploy.mapping.TraversabilityMap`, so layers go in without a flip.
"""

from __future__ import annotations

import array
import sys

import cv2
import numpy as np

from trav.tools.bag_messages import (
    compressed_to_rgb,
    image_to_rgb,
    pointcloud2_to_points,
    poses_from_arrays,
    quat,
    stamp_to_sec,
    vec,
)

__all__ = ["stamp_to_sec", "to_stamp", "header", "decode_image", "decode_cloud", "odometry_pose",
           "prob_image", "rgb_image", "compressed_image", "cloud", "occupancy_grid", "odometry"]

_FLOAT32 = 7  # sensor_msgs/PointField.FLOAT32
_BIG = sys.byteorder == "big"


def to_stamp(t: float):
    """float64 seconds -> ``builtin_interfaces/Time`` (rounded to the nanosecond)."""
    from builtin_interfaces.msg import Time

    ns = int(round(float(t) * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header(t_or_stamp, frame_id: str):
    """``std_msgs/Header`` with a stamp (float seconds or a ``Time``) and a frame id."""
    from std_msgs.msg import Header

    stamp = to_stamp(t_or_stamp) if isinstance(t_or_stamp, (float, int, np.floating)) else t_or_stamp
    return Header(stamp=stamp, frame_id=str(frame_id))


def _bytes(a: np.ndarray, code: str = "B") -> array.array:
    """A numpy array's bytes as the ``array.array`` rclpy stores ``uint8[]`` / ``int8[]`` in
    (one copy, no per-element Python work)."""
    out = array.array(code)
    out.frombytes(np.ascontiguousarray(a).tobytes())
    return out


# ---- decoding ---------------------------------------------------------------------------------

def decode_image(msg, topic: str) -> np.ndarray:
    """``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8, mono8) or ``CompressedImage`` (jpeg,
    png) -> (H, W, 3) uint8 RGB. Raises ``BagImportError`` naming ``topic``."""
    if hasattr(msg, "encoding"):
        return image_to_rgb(msg, topic)
    return compressed_to_rgb(msg, topic)[0]


def decode_cloud(msg, topic: str) -> np.ndarray:
    """``sensor_msgs/PointCloud2`` -> (N, 4) float32 ``x, y, z, intensity`` in the cloud's
    frame, no-returns (NaN/inf or all-zero xyz) removed, intensity 0 without such a field.
    Raises ``BagImportError`` (no x/y/z field, unknown datatype, truncated data)."""
    return pointcloud2_to_points(msg, topic)


def odometry_pose(msg) -> np.ndarray:
    """``nav_msgs/Odometry`` -> (4, 4) float64 ``T_odom_child`` (``pose.pose``). Raises
    ``BagImportError`` for a zero / NaN quaternion."""
    p = msg.pose.pose
    return poses_from_arrays(np.asarray(vec(p.position)), np.asarray(quat(p.orientation)), "odometry")[0]


# ---- encoding ---------------------------------------------------------------------------------

def prob_image(prob: np.ndarray, hdr):
    """(H, W) float32 probability -> ``sensor_msgs/Image`` ``32FC1`` (host byte order)."""
    from sensor_msgs.msg import Image

    p = np.ascontiguousarray(prob, dtype=np.float32)
    H, W = p.shape
    return Image(header=hdr, height=H, width=W, encoding="32FC1", is_bigendian=int(_BIG), step=4 * W, data=_bytes(p))


def rgb_image(rgb: np.ndarray, hdr):
    """(H, W, 3) uint8 RGB -> ``sensor_msgs/Image`` ``rgb8``."""
    from sensor_msgs.msg import Image

    H, W = rgb.shape[:2]
    return Image(header=hdr, height=H, width=W, encoding="rgb8", is_bigendian=0, step=3 * W, data=_bytes(rgb))


def compressed_image(rgb: np.ndarray, hdr, fmt: str = "png"):
    """(H, W, 3) uint8 RGB -> ``sensor_msgs/CompressedImage`` (``png``: lossless, ``jpeg``)."""
    from sensor_msgs.msg import CompressedImage

    ok, buf = cv2.imencode(".png" if fmt == "png" else ".jpg", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise ValueError(f"could not encode the image as {fmt}")
    return CompressedImage(header=hdr, format=fmt, data=_bytes(buf))


def cloud(columns: dict[str, np.ndarray], hdr):
    """Named (N,) columns -> an unorganised ``sensor_msgs/PointCloud2`` of float32 fields in
    that order (e.g. ``x, y, z, intensity, traversability``; NaN where a value is unknown)."""
    from sensor_msgs.msg import PointCloud2, PointField

    names = list(columns)
    n = len(next(iter(columns.values()))) if names else 0
    data = np.empty((n, len(names)), dtype=">f4" if _BIG else "<f4")
    for k, name in enumerate(names):
        data[:, k] = columns[name]
    fields = [PointField(name=name, offset=4 * k, datatype=_FLOAT32, count=1) for k, name in enumerate(names)]
    step = 4 * len(names)
    return PointCloud2(header=hdr, height=1, width=n, fields=fields, is_bigendian=_BIG, point_step=step,
                       row_step=step * n, data=_bytes(data), is_dense=False)


def occupancy_grid(values: np.ndarray, origin: tuple[float, float], resolution: float, hdr):
    """(n, n) int8 occupancy (row i = world y, column j = world x; 0..100, -1 unknown) whose
    cell (0, 0) has its lower-left corner at ``origin`` -> ``nav_msgs/OccupancyGrid``."""
    from geometry_msgs.msg import Pose
    from nav_msgs.msg import MapMetaData, OccupancyGrid

    H, W = values.shape
    pose = Pose()
    pose.position.x, pose.position.y = float(origin[0]), float(origin[1])
    pose.orientation.w = 1.0
    info = MapMetaData(map_load_time=hdr.stamp, resolution=float(resolution), width=W, height=H, origin=pose)
    return OccupancyGrid(header=hdr, info=info, data=_bytes(np.asarray(values, np.int8), "b"))


def odometry(T: np.ndarray, hdr, child_frame_id: str):
    """(4, 4) ``T_odom_child`` -> ``nav_msgs/Odometry`` (pose only; twist zero, covariances 0)."""
    from nav_msgs.msg import Odometry
    from scipy.spatial.transform import Rotation

    msg = Odometry(header=hdr, child_frame_id=str(child_frame_id))
    p = msg.pose.pose
    p.position.x, p.position.y, p.position.z = (float(v) for v in T[:3, 3])
    q = Rotation.from_matrix(T[:3, :3]).as_quat()  # x, y, z, w
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = (float(v) for v in q)
    return msg
