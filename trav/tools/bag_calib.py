"""Calibration files the bag importer accepts instead of ``CameraInfo`` / ``/tf_static``.

Intrinsics YAML, either of
  * trav's own ``calib.yaml`` keys: ``K`` (3x3 rows), ``image_size: [W, H]``, ``dist`` (optional);
  * ROS ``camera_calibration`` output (``ost.yaml``): ``image_width``, ``image_height``,
    ``camera_matrix: {data: [9 values]}``, ``distortion_model``, ``distortion_coefficients: {data}``.

Extrinsic YAML: ``T_cam_lidar`` (4x4 or 3x4 rows, maps LiDAR points into the OpenCV camera
frame x right, y down, z forward), or ``T_lidar_cam`` (its inverse). A whole ``calib.yaml``
works too. Base-LiDAR YAML (when the bag has no ``/tf_static`` between them): ``T_base_lidar``
(maps LiDAR points into the odometry's base frame) or ``T_lidar_base``. ``distortion_model:
equidistant`` (either format) selects the fisheye model (``dist`` = k1..k4).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trav.datasets.folder import read_yaml
from trav.io import DataError
from trav.tools.bag_messages import BagImportError


def _load(path: str | Path, what: str) -> dict:
    try:
        return read_yaml(Path(path), f"{what} file")
    except DataError as e:
        raise BagImportError(str(e)) from None


def load_intrinsics_yaml(path: str | Path) -> tuple[np.ndarray, np.ndarray | None, tuple[int, int], str]:
    """Read intrinsics: ``(K (3, 3) float64, dist (k,) float64 or None, (W, H),
    distortion_model)`` (``plumb_bob`` or ``equidistant``)."""
    model = "plumb_bob"
    data = _load(path, "intrinsics")
    try:
        if "K" in data:
            K = np.array(data["K"], dtype=np.float64).reshape(3, 3)
            size = tuple(int(v) for v in data["image_size"])
            d = data.get("dist")
            model = str(data.get("distortion_model") or "plumb_bob")
        elif "camera_matrix" in data:
            K = np.array(data["camera_matrix"]["data"], dtype=np.float64).reshape(3, 3)
            size = (int(data["image_width"]), int(data["image_height"]))
            d = (data.get("distortion_coefficients") or {}).get("data")
            model = str(data.get("distortion_model", "plumb_bob"))
            if d is not None and np.any(np.asarray(d, float) != 0) and model not in (
                    "plumb_bob", "rational_polynomial", "equidistant"):
                raise BagImportError(f"{path}: distortion model {model!r} is neither OpenCV's pinhole "
                                     "model nor equidistant (fisheye)")
        else:
            raise BagImportError(
                f"{path}: no intrinsics found; expected keys K + image_size (trav calib.yaml) or "
                "camera_matrix + image_width + image_height (ROS camera_calibration)"
            )
    except (KeyError, TypeError, ValueError) as e:
        if isinstance(e, BagImportError):
            raise
        raise BagImportError(f"{path}: malformed intrinsics ({e.__class__.__name__}: {e})") from None
    dist = None if d is None else np.asarray(d, dtype=np.float64).ravel()
    if dist is not None and not np.any(dist != 0) and model != "equidistant":
        dist = None
    if len(size) != 2 or min(size) <= 0 or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise BagImportError(f"{path}: intrinsics need positive fx, fy and image size, got K={K.tolist()}, size={size}")
    return K, dist, size, model  # type: ignore[return-value]


def load_extrinsic_yaml(path: str | Path) -> np.ndarray:
    """Read ``T_cam_lidar`` (4, 4) float64 from ``T_cam_lidar`` or ``T_lidar_cam``."""
    return load_transform_yaml(path, "T_cam_lidar", "T_lidar_cam")


def load_transform_yaml(path: str | Path, key: str, inverse_key: str) -> np.ndarray:
    """Read a rigid transform (4, 4) float64 stored under ``key`` (4x4 or 3x4 rows), or its
    inverse under ``inverse_key``."""
    data = _load(path, key)
    name = key if key in data else inverse_key if inverse_key in data else None
    if name is None:
        raise BagImportError(f"{path}: no {key} (or {inverse_key}) key; has {sorted(data)}")
    try:
        M = np.array(data[name], dtype=np.float64)
    except (TypeError, ValueError):
        raise BagImportError(f"{path}: {name} is not a numeric matrix") from None
    if M.shape == (3, 4):
        M = np.vstack([M, [0, 0, 0, 1]])
    if M.shape != (4, 4) or not np.allclose(M[3], [0, 0, 0, 1]):
        raise BagImportError(f"{path}: {name} must be 4x4 (or 3x4) rows with last row 0 0 0 1")
    R = M[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
        raise BagImportError(f"{path}: the rotation part of {name} is not a rotation matrix")
    return M if name == key else np.linalg.inv(M)
