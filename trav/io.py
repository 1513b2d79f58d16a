"""Readers and writers for the raw files every adapter meets, with errors that name the file.

Each reader raises :class:`DataError` (a ``ValueError``) whose message starts with the path
and says what is wrong, so a bad file in a long run is never a silent wrong result.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from trav.errors import DataError  # noqa: F401  (re-exported: readers raise it)


def read_scan(path: str | Path, *, allow_empty: bool = False) -> np.ndarray:
    """Read a KITTI-style scan: little-endian float32 records ``x, y, z, intensity``.

    Returns (N, 4) float32 in the LiDAR frame with exact-zero returns (``x=y=z=0``, the
    "no return" of organised Ouster scans) removed. Raises :class:`DataError` for a missing
    file, a size that is not a multiple of 16 bytes, NaN/inf values, or (unless
    ``allow_empty``) a scan with no valid point.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: LiDAR scan not found")
    size = path.stat().st_size
    if size % 16:
        raise DataError(
            f"{path}: size {size} bytes is not a multiple of 16 (x,y,z,intensity float32); "
            "the file is truncated or not a KITTI-style .bin"
        )
    pts = np.fromfile(path, dtype="<f4").reshape(-1, 4)
    if not np.all(np.isfinite(pts)):
        bad = int((~np.isfinite(pts)).any(axis=1).sum())
        raise DataError(f"{path}: {bad} of {len(pts)} points contain NaN or inf")
    pts = pts[np.any(pts[:, :3] != 0, axis=1)]
    if len(pts) == 0 and not allow_empty:
        raise DataError(f"{path}: scan has no valid points (empty or all zeros)")
    return np.ascontiguousarray(pts, dtype=np.float32)


def read_scan_raw(path: str | Path) -> np.ndarray:
    """Like :func:`read_scan` but keeps every record (zeros included), for per-point labels
    that index the file's records one to one. Returns (N, 4) float32."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: LiDAR scan not found")
    size = path.stat().st_size
    if size % 16:
        raise DataError(f"{path}: size {size} bytes is not a multiple of 16 (x,y,z,intensity float32)")
    return np.fromfile(path, dtype="<f4").reshape(-1, 4)


def write_scan(path: str | Path, points: np.ndarray) -> None:
    """Write (N, 4) points as little-endian float32 ``x, y, z, intensity`` (atomically)."""
    pts = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 4)
    atomic_write_bytes(path, pts.tobytes())


def read_image(path: str | Path) -> np.ndarray:
    """Read an image file as (H, W, 3) uint8 RGB. Raises :class:`DataError` if unreadable."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: image not found")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DataError(f"{path}: unreadable image (corrupt or not an image format OpenCV reads)")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def read_mask(path: str | Path) -> np.ndarray:
    """Read a single-channel label image (8 or 16 bit PNG) as (H, W) int32."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: label image not found")
    m = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if m is None:
        raise DataError(f"{path}: unreadable label image")
    if m.ndim == 3:
        raise DataError(
            f"{path}: label image has {m.shape[2]} channels; expected a single-channel id image"
        )
    return m.astype(np.int32)


def write_png(path: str | Path, array: np.ndarray, *, rgb: bool = False) -> None:
    """Write a uint8/uint16 array as PNG atomically; ``rgb=True`` for (H, W, 3) RGB input."""
    arr = cv2.cvtColor(array, cv2.COLOR_RGB2BGR) if rgb else array
    ok, buf = cv2.imencode(".png", arr)
    if not ok:
        raise DataError(f"{path}: could not encode PNG")
    atomic_write_bytes(path, buf.tobytes())


def read_point_labels(path: str | Path, n_points: int | None = None) -> np.ndarray:
    """Read SemanticKITTI-style per-point labels: uint32, lower 16 bits = class id.

    Returns (N,) int32 class ids; checks the count against ``n_points`` when given.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: point label file not found")
    size = path.stat().st_size
    if size % 4:
        raise DataError(f"{path}: size {size} bytes is not a multiple of 4 (uint32 labels)")
    lab = (np.fromfile(path, dtype="<u4") & 0xFFFF).astype(np.int32)
    if n_points is not None and len(lab) != n_points:
        raise DataError(f"{path}: {len(lab)} labels for a scan of {n_points} points")
    return lab


def write_point_labels(path: str | Path, labels: np.ndarray) -> None:
    atomic_write_bytes(path, np.ascontiguousarray(labels, dtype="<u4").tobytes())


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename, so a
    reader (or a killed writer) never sees a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))
