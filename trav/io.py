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


def returns_mask(records: np.ndarray) -> np.ndarray:
    """The no-return rule every adapter and the bag importer share: which records of a raw scan
    are real returns.

    LiDAR drivers mark a beam that saw nothing either with NaN/inf coordinates (organised
    Ouster / ROS clouds) or with ``x = y = z = 0`` (KITTI-style files of organised scans);
    both are no-returns. Args: ``records`` (N, 3+) float, x, y, z first. Returns (N,) bool,
    True where x, y, z are all finite and not all zero. (A non-finite intensity of a real
    return is not a no-return: :func:`drop_no_returns` sets it to 0.)
    """
    r = np.asarray(records)
    xyz = r[:, :3]
    return np.isfinite(xyz).all(axis=1) & np.any(xyz != 0, axis=1)


def drop_no_returns(records: np.ndarray, path: str | Path, *, allow_empty: bool = False
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Apply :func:`returns_mask` to a raw (N, 4) scan.

    Returns ``(points (M, 4) float32 C-contiguous, keep (N,) bool)``; ``keep`` lets per-record
    labels follow the kept points. A non-finite intensity becomes 0. Raises
    :class:`DataError` naming ``path`` when no record is a return (unless ``allow_empty``).
    """
    keep = returns_mask(records)
    if not keep.any() and not allow_empty:
        raise DataError(f"{path}: scan has no valid points ({len(records)} records, all empty, "
                        "zero or NaN no-returns)")
    pts = np.array(records[keep], dtype=np.float32)
    bad_i = ~np.isfinite(pts[:, 3])
    if bad_i.any():
        pts[bad_i, 3] = 0.0
    return np.ascontiguousarray(pts), keep


def read_scan(path: str | Path, *, allow_empty: bool = False) -> np.ndarray:
    """Read a KITTI-style scan: little-endian float32 records ``x, y, z, intensity``.

    Returns (N, 4) float32 in the LiDAR frame with the no-returns (NaN/inf or ``x=y=z=0``
    records, :func:`returns_mask`) removed. Raises :class:`DataError` for a missing file, a
    size that is not a multiple of 16 bytes, or (unless ``allow_empty``) a scan with no valid
    point.
    """
    return drop_no_returns(read_scan_raw(path), path, allow_empty=allow_empty)[0]


def read_scan_raw(path: str | Path) -> np.ndarray:
    """Like :func:`read_scan` but keeps every record (no-returns included), for per-point
    labels that index the file's records one to one. Returns (N, 4) float32."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: LiDAR scan not found")
    size = path.stat().st_size
    if size % 16:
        raise DataError(
            f"{path}: size {size} bytes is not a multiple of 16 (x,y,z,intensity float32); "
            "the file is truncated or not a KITTI-style .bin"
        )
    return np.fromfile(path, dtype="<f4").reshape(-1, 4)


def write_scan(path: str | Path, points: np.ndarray) -> None:
    """Write (N, 4) points as little-endian float32 ``x, y, z, intensity`` (atomically)."""
    pts = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 4)
    atomic_write_bytes(path, pts.tobytes())


# the last bytes of a whole file: JPEG's EOI marker, PNG's IEND chunk (with its CRC)
_JPEG_EOI = b"\xff\xd9"
_PNG_IEND = b"IEND\xaeB`\x82"


def check_complete_image(path: Path, data: bytes) -> None:
    """Raise :class:`DataError` when a JPEG or PNG file ends before its end marker.

    OpenCV decodes a truncated JPEG without an error (the missing rows come back grey), so a
    half-copied frame would otherwise be labelled as if it were real. Trailing padding after
    the marker (zeros, whitespace, as some cameras write) is accepted."""
    tail = data[-4096:].rstrip(b"\x00\r\n\t ")
    if data[:2] == b"\xff\xd8" and not tail.endswith(_JPEG_EOI):
        raise DataError(f"{path}: JPEG is truncated (no end-of-image marker FFD9); re-copy or re-export the frame")
    if data[:8] == b"\x89PNG\r\n\x1a\n" and _PNG_IEND not in tail[-64:]:
        raise DataError(f"{path}: PNG is truncated (no IEND chunk); re-copy or re-export the frame")


def _decode(path: Path, flags: int, what: str) -> np.ndarray:
    if not path.is_file():
        raise DataError(f"{path}: {what} not found")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise DataError(f"{path}: cannot read {what} ({e.strerror})") from None
    check_complete_image(path, data)
    img = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    if img is None:
        raise DataError(f"{path}: unreadable {what} (corrupt or not an image format OpenCV reads)")
    return img


def read_image(path: str | Path) -> np.ndarray:
    """Read an image file as (H, W, 3) uint8 RGB. Raises :class:`DataError` if missing,
    unreadable or truncated (see :func:`check_complete_image`)."""
    img = _decode(Path(path), cv2.IMREAD_COLOR, "image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def read_mask(path: str | Path) -> np.ndarray:
    """Read a single-channel label image (8 or 16 bit PNG) as (H, W) int32."""
    path = Path(path)
    m = _decode(path, cv2.IMREAD_UNCHANGED, "label image")
    if m.ndim == 3:
        raise DataError(
            f"{path}: label image has {m.shape[2]} channels; expected a single-channel id image"
        )
    return m.astype(np.int32)


def check_label_size(label: np.ndarray, image: np.ndarray, path: str | Path) -> np.ndarray:
    """``label`` (H, W) returned unchanged when it has ``image``'s (H, W, 3) size; otherwise a
    :class:`DataError` naming ``path`` (a label image is never resized to fit)."""
    if label.shape[:2] != image.shape[:2]:
        raise DataError(f"{path}: label image is {label.shape[1]}x{label.shape[0]} but its camera "
                        f"image is {image.shape[1]}x{image.shape[0]}; write it at the image's size")
    return label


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


def current_umask() -> int:
    """The process's umask (read without changing it where Linux allows)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)  # elsewhere: set and restore (not thread-safe, but brief)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and a rename, so a
    reader (or a killed writer) never sees a half-written file.

    The data are fsync'ed before the rename (after a power cut the name never points at an
    empty file), and the file gets the mode a plain ``open`` would give (``0666 & ~umask``),
    not ``mkstemp``'s 0600, so a store shared by a team stays readable. A writer killed
    mid-write leaves a ``.<name>.*.tmp`` file (see :func:`remove_stale_tmp`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fchmod(f.fileno(), 0o666 & ~current_umask())
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def remove_stale_tmp(folder: str | Path, older_than_s: float = 600.0) -> int:
    """Delete :func:`atomic_write_bytes` leftovers (``.*.tmp``) in ``folder`` older than
    ``older_than_s`` seconds; younger ones may be another process's write in flight (label
    shards share a store). Returns how many were removed."""
    import time

    n, now = 0, time.time()
    for p in Path(folder).glob(".*.tmp"):
        try:
            if now - p.stat().st_mtime > older_than_s:
                p.unlink()
                n += 1
        except FileNotFoundError:  # renamed or removed by its writer meanwhile
            pass
    return n


def file_fingerprint(paths) -> str:
    """A short hash of the names, sizes and modification times of ``paths`` (a missing file
    counts as size and mtime -1): cheap (one ``stat`` each) and changed by any edit, copy
    or replacement of a file. Returns 16 hex characters."""
    import hashlib

    parts = []
    for p in paths:
        try:
            st = os.stat(p)
            parts.append(f"{p}|{st.st_size}|{st.st_mtime_ns}")
        except FileNotFoundError:
            parts.append(f"{p}|-1|-1")
    return hashlib.sha1("\n".join(parts).encode()).hexdigest()[:16]
