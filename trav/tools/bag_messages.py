"""Decoding of the ROS messages the bag importer reads, into numpy arrays.

Works on the message objects ``rosbags`` deserialises (ROS 1 and ROS 2 alike: rosbags names
every type ``pkg/msg/Type``). Clouds and images are decoded with numpy structured dtypes and
OpenCV, never with a Python loop over points or pixels.

Frames: a ``PointCloud2`` is returned in its own ``header.frame_id`` (ROS body frames, REP 103,
are x forward, y left, z up, like trav's LiDAR frame); poses are ``T_parent_child`` (maps
child-frame points into the parent frame), as ROS ``/tf`` and ``nav_msgs/Odometry`` define them.
"""

from __future__ import annotations

import cv2
import numpy as np

from trav.errors import TravError
from trav.io import drop_no_returns


class BagImportError(TravError, ValueError):
    """The bag cannot be imported as asked. The message names the topic, frame or file and
    says what is wrong (and, where it helps, what the bag has instead)."""


IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
CLOUD_TYPES = ("sensor_msgs/msg/PointCloud2",)
ODOM_TYPES = ("nav_msgs/msg/Odometry",)
TF_TYPES = ("tf2_msgs/msg/TFMessage",)
CAMERA_INFO_TYPES = ("sensor_msgs/msg/CameraInfo",)

# sensor_msgs/PointField datatype constants -> numpy type codes
_POINTFIELD_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
# fields read as intensity, in order of preference ("i" is what some drivers call it)
INTENSITY_FIELDS = ("intensity", "i")

# raw sensor_msgs/Image encodings: channels and the OpenCV conversion to RGB
_RAW_ENCODINGS: dict[str, tuple[int, int | None]] = {
    "rgb8": (3, None),
    "bgr8": (3, cv2.COLOR_BGR2RGB),
    "rgba8": (4, cv2.COLOR_RGBA2RGB),
    "bgra8": (4, cv2.COLOR_BGRA2RGB),
    "mono8": (1, cv2.COLOR_GRAY2RGB),
}


def stamp_to_sec(stamp) -> float:
    """``builtin_interfaces/Time`` (``sec``, ``nanosec``) -> float64 seconds."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def message_time(msg, bag_time_ns: int) -> float:
    """The message's ``header.stamp`` in seconds (the sensor's capture time); the bag's record
    time when the stamp is zero (drivers that never fill it)."""
    t = stamp_to_sec(msg.header.stamp)
    return t if t > 0 else bag_time_ns * 1e-9


def _field(msg, *names):
    """The first attribute of ``msg`` among ``names`` (ROS 1 ``K`` vs ROS 2 ``k``)."""
    for n in names:
        if hasattr(msg, n):
            return getattr(msg, n)
    raise AttributeError(f"{type(msg).__name__} has none of the fields {names}")


def pointcloud2_to_points(msg, topic: str, *, intensity_scale: float = 1.0) -> np.ndarray:
    """Decode a ``sensor_msgs/PointCloud2`` into (N, 4) float32 ``x, y, z, intensity``.

    Points stay in the cloud's own frame (``msg.header.frame_id``). Points with a NaN/inf
    coordinate (the "no return" of organised clouds) and exact-zero points are dropped;
    intensity is the ``intensity`` (or ``i``) field times ``intensity_scale``, 0 where the cloud
    has no such field or the value is not finite. Raises :class:`BagImportError` for a cloud
    without x/y/z fields, an unknown field datatype or truncated data.
    """
    fields = {f.name: f for f in msg.fields}
    missing = [n for n in ("x", "y", "z") if n not in fields]
    if missing:
        raise BagImportError(
            f"{topic}: PointCloud2 has no {'/'.join(missing)} field(s) (it has "
            f"{sorted(fields) or 'no fields'}); trav needs x, y, z and optionally intensity"
        )
    inten = next((n for n in INTENSITY_FIELDS if n in fields), None)
    use = ["x", "y", "z"] + ([inten] if inten else [])
    endian = ">" if msg.is_bigendian else "<"
    formats = []
    for n in use:
        code = _POINTFIELD_DTYPES.get(int(fields[n].datatype))
        if code is None:
            raise BagImportError(f"{topic}: PointCloud2 field {n!r} has unknown datatype {fields[n].datatype}")
        formats.append(endian + code)
    step = int(msg.point_step)
    try:
        dt = np.dtype({"names": use, "formats": formats,
                       "offsets": [int(fields[n].offset) for n in use], "itemsize": step})
    except ValueError as e:
        raise BagImportError(f"{topic}: PointCloud2 fields do not fit its point_step {step}: {e}") from None
    width, height = int(msg.width), int(msg.height)
    data = np.asarray(msg.data, dtype=np.uint8)
    row_bytes = width * step
    row_step = max(int(msg.row_step), row_bytes) if height == 1 else int(msg.row_step)
    if row_step < row_bytes or data.size < (height - 1) * row_step + row_bytes:
        raise BagImportError(
            f"{topic}: PointCloud2 data has {data.size} bytes, too few for height {height} x "
            f"width {width} points of {step} bytes (row_step {msg.row_step}); truncated message?"
        )
    if height > 1 and row_step != row_bytes:  # rows padded to row_step bytes
        data = np.pad(data, (0, max(0, height * row_step - data.size)))
        data = data[: height * row_step].reshape(height, row_step)[:, :row_bytes]
    rec = np.frombuffer(np.ascontiguousarray(data).ravel()[: width * height * step], dtype=dt)
    pts = np.zeros((len(rec), 4), dtype=np.float32)
    for k, n in enumerate(("x", "y", "z")):
        pts[:, k] = rec[n]
    if inten:
        pts[:, 3] = rec[inten].astype(np.float64) * intensity_scale
    # the folder readers' rule (trav.io.returns_mask): NaN/inf or all-zero xyz = no return
    return drop_no_returns(pts, topic, allow_empty=True)[0]


def image_to_rgb(msg, topic: str) -> np.ndarray:
    """Decode a raw ``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8, mono8) into (H, W, 3)
    uint8 RGB, honouring the row ``step`` (padded rows)."""
    enc = str(msg.encoding).lower()
    if enc not in _RAW_ENCODINGS:
        raise BagImportError(
            f"{topic}: image encoding {msg.encoding!r} is not supported; use one of "
            f"{sorted(_RAW_ENCODINGS)} (or a jpeg/png CompressedImage topic)"
        )
    ch, code = _RAW_ENCODINGS[enc]
    H, W, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if step < W * ch or data.size < H * step:
        raise BagImportError(
            f"{topic}: image data has {data.size} bytes for {W}x{H} {enc} with step {step}"
        )
    arr = data[: H * step].reshape(H, step)[:, : W * ch].reshape(H, W, ch)
    rgb = arr if code is None else cv2.cvtColor(np.ascontiguousarray(arr), code)
    return np.ascontiguousarray(rgb.reshape(H, W, 3))


def compressed_to_rgb(msg, topic: str) -> tuple[np.ndarray, str, bytes]:
    """Decode a ``sensor_msgs/CompressedImage`` (jpeg or png, told apart by their magic bytes,
    not the free-form ``format`` string). Returns ``(rgb (H, W, 3) uint8, ext, raw bytes)`` so
    the importer can store the original file (no re-encoding loss) as ``<id><ext>``."""
    raw = np.asarray(msg.data, dtype=np.uint8)
    head = raw[:8].tobytes()
    if head.startswith(b"\xff\xd8"):
        ext = ".jpg"
    elif head.startswith(b"\x89PNG"):
        ext = ".png"
    else:
        raise BagImportError(
            f"{topic}: CompressedImage format {msg.format!r} is neither jpeg nor png "
            "(compressedDepth and other codecs are not camera images trav can use)"
        )
    bgr = cv2.imdecode(raw, cv2.IMREAD_COLOR)
    if bgr is None:
        raise BagImportError(f"{topic}: CompressedImage ({ext[1:]}) could not be decoded")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), ext, raw.tobytes()


def poses_from_arrays(xyz: np.ndarray, q_xyzw: np.ndarray, what: str) -> np.ndarray:
    """(T, 3) translations and (T, 4) quaternions ``x, y, z, w`` -> (T, 4, 4) float64 poses.
    A zero-norm quaternion (an unset orientation) raises :class:`BagImportError`."""
    from scipy.spatial.transform import Rotation

    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(q_xyzw, dtype=np.float64).reshape(-1, 4)
    norm = np.linalg.norm(q, axis=1)
    if np.any(norm < 1e-9) or not np.all(np.isfinite(q)) or not np.all(np.isfinite(xyz)):
        raise BagImportError(f"{what}: pose with a zero/NaN quaternion or NaN translation")
    out = np.tile(np.eye(4), (len(xyz), 1, 1))
    if len(xyz):
        out[:, :3, :3] = Rotation.from_quat(q / norm[:, None]).as_matrix()
        out[:, :3, 3] = xyz
    return out


def vec(v) -> list[float]:
    """A ``geometry_msgs`` Vector3/Point as ``[x, y, z]``."""
    return [float(v.x), float(v.y), float(v.z)]


def quat(q) -> list[float]:
    """A ``geometry_msgs/Quaternion`` as ``[x, y, z, w]`` (scipy's order)."""
    return [float(q.x), float(q.y), float(q.z), float(q.w)]


def camera_info_intrinsics(msg, topic: str, *, rectified: bool = False):
    """``sensor_msgs/CameraInfo`` -> ``(K (3, 3), dist or None, (W, H), distortion_model)``.

    ``rectified=True`` is for ``image_rect`` topics: K is the left 3x3 of the projection
    matrix P and there is no distortion. Otherwise K is ``CameraInfo.K`` and ``dist`` is
    ``CameraInfo.D`` (OpenCV order for ``plumb_bob``/``rational_polynomial``; k1..k4 for
    ``equidistant``, the fisheye model) when non-zero.
    """
    model = "plumb_bob"
    size = (int(msg.width), int(msg.height))
    if rectified:
        K = np.asarray(_field(msg, "p", "P"), dtype=np.float64).reshape(3, 4)[:, :3]
        dist = None
    else:
        K = np.asarray(_field(msg, "k", "K"), dtype=np.float64).reshape(3, 3)
        d = np.asarray(_field(msg, "d", "D"), dtype=np.float64).ravel()
        dist = d if d.size and np.any(d != 0) else None
        model = str(msg.distortion_model) or "plumb_bob"
        if model == "equidistant":
            dist = d[:4] if d.size else np.zeros(4)
        elif dist is not None and model not in ("plumb_bob", "rational_polynomial"):
            raise BagImportError(
                f"{topic}: distortion model {model!r} is neither OpenCV's pinhole model nor "
                "equidistant; record the rectified image (image_rect) and pass --rectified, or "
                "give --intrinsics YAML"
            )
    if K[0, 0] <= 0 or K[1, 1] <= 0 or size[0] <= 0 or size[1] <= 0:
        raise BagImportError(
            f"{topic}: CameraInfo is not calibrated (fx={K[0, 0]}, fy={K[1, 1]}, size {size}); "
            "give --intrinsics YAML instead"
        )
    return K, dist, size, model
