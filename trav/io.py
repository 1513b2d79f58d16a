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

#: the columns of a scan file unless its calibration says otherwise (``lidar_fields``)
DEFAULT_LIDAR_FIELDS = ("x", "y", "z", "intensity")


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


def read_scan(path: str | Path, *, allow_empty: bool = False, fields=DEFAULT_LIDAR_FIELDS) -> np.ndarray:
    """Read a KITTI-style scan: little-endian float32 records ``x, y, z, intensity``.

    Returns (N, 4) float32 in the LiDAR frame with the no-returns (NaN/inf or ``x=y=z=0``
    records, :func:`returns_mask`) removed. Raises :class:`DataError` for a missing file, a
    size that does not fit whole records of ``fields`` (:func:`read_scan_raw`), or (unless
    ``allow_empty``) a scan with no valid point.
    """
    return drop_no_returns(read_scan_raw(path, fields), path, allow_empty=allow_empty)[0]


def check_lidar_fields(fields, where: str = "lidar_fields") -> tuple[str, ...]:
    """Validate a scan's column names (one float32 each, in file order; e.g. ``[x, y, z,
    intensity, ring]``). x, y and z are required; ``intensity`` is optional (0 without it);
    any other name is a column that is read past. Raises :class:`DataError` naming ``where``."""
    if isinstance(fields, str) or not hasattr(fields, "__iter__"):
        raise DataError(f"{where}: expected a list of column names such as [x, y, z, intensity, ring], "
                        f"got {fields!r}")
    names = tuple(str(f) for f in fields)
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise DataError(f"{where}: the scan's columns {list(names)} lack {missing}; "
                        "name the columns of each float32 record in file order")
    dup = sorted({n for n in names if names.count(n) > 1 and n in DEFAULT_LIDAR_FIELDS})
    if dup:
        raise DataError(f"{where}: column {dup[0]!r} is named twice in {list(names)}")
    return names


def _columns_it_reads_as(flat: np.ndarray) -> int | None:
    """Heuristic for a scan of more columns read as 4 (its size fits both strides).

    A driver writes a scan in beam or firing order, so consecutive records are near each other
    in space; read with the wrong stride, every record mixes parts of two points and a ring or
    time column, and consecutive "points" jump. Returns the smallest column count from 5 to 16
    (records of up to 64 bytes, e.g. a point cloud's padded 32-byte x, y, z, intensity, ring,
    time) whose reading is far smoother than the 4-column one (median step between
    consecutive x, y, z at most a fifth: a median, so far returns among near ones do not
    count), else None. Looks at the first 10,080 values only (a few ms); each candidate cuts
    them to whole records."""
    head = flat[:10080]

    def roughness(cols: int) -> float:
        xyz = head[: len(head) // cols * cols].reshape(-1, cols)[:, :3].astype(np.float64)
        ok = np.isfinite(xyz).all(axis=1) & np.any(xyz != 0, axis=1)
        xyz = xyz[ok]
        if len(xyz) < 50:
            return np.inf
        return float(np.median(np.linalg.norm(np.diff(xyz, axis=0), axis=1)))

    if len(flat) < 4 * 200:
        return None
    four = roughness(4)
    for cols in range(5, 17):
        if len(flat) % cols == 0 and roughness(cols) * 5 < four:
            return cols
    return None


def read_scan_raw(path: str | Path, fields=DEFAULT_LIDAR_FIELDS) -> np.ndarray:
    """Like :func:`read_scan` but keeps every record (no-returns included), for per-point
    labels that index the file's records one to one.

    ``fields``: the names of the file's float32 columns in order (``calib.yaml``'s
    ``lidar_fields``, default x, y, z, intensity). Returns (N, 4) float32 x, y, z, intensity
    (0 where the file has no intensity column). Raises :class:`DataError` naming the file and
    the columns when its size does not fit whole records, and when a file read with the default
    four columns reads far more consistently with 5 to 16 (x, y, z, intensity, ring...: set
    lidar_fields)."""
    path = Path(path)
    names = check_lidar_fields(fields)
    if not path.is_file():
        raise DataError(f"{path}: LiDAR scan not found")
    size = path.stat().st_size
    rec = 4 * len(names)
    if size % rec:
        raise DataError(
            f"{path}: size {size} bytes is not a whole number of {rec}-byte records "
            f"({', '.join(names)}: float32 each); the file is truncated, or its columns are other "
            "than these: set lidar_fields in the sequence's calib.yaml (e.g. [x, y, z, intensity, ring])"
        )
    flat = np.fromfile(path, dtype="<f4")
    if names == DEFAULT_LIDAR_FIELDS:
        cols = _columns_it_reads_as(flat)
        if cols is not None:
            raise DataError(
                f"{path}: the file reads as {cols} float32 columns per point, not 4 (x, y, z, "
                "intensity): set lidar_fields in the sequence's calib.yaml to its columns in order, "
                "e.g. [x, y, z, intensity, ring]"
            )
        return flat.reshape(-1, 4)
    table = flat.reshape(-1, len(names))
    out = np.zeros((len(table), 4), np.float32)
    for j, c in enumerate(DEFAULT_LIDAR_FIELDS):
        if c in names:
            out[:, j] = table[:, names.index(c)]
    return out


def write_scan(path: str | Path, points: np.ndarray) -> None:
    """Write (N, 4) points (or a flat array of whole records) as little-endian float32
    ``x, y, z, intensity`` (atomically). Raises ``ValueError`` naming ``path`` for any other
    shape: an (N, 3) array whose size happens to be a multiple of 4 would otherwise be written
    as garbage records."""
    pts = np.ascontiguousarray(points, dtype="<f4")
    if not ((pts.ndim == 2 and pts.shape[1] == 4) or (pts.ndim == 1 and pts.size % 4 == 0)):
        raise ValueError(f"{path}: write_scan takes (N, 4) points x, y, z, intensity (or a flat "
                         f"array of whole records); got shape {pts.shape}")
    atomic_write_bytes(path, pts.reshape(-1, 4).tobytes())


# the last bytes of a whole file: JPEG's EOI marker, PNG's IEND chunk (with its CRC)
_JPEG_EOI = b"\xff\xd9"
_PNG_IEND = b"IEND\xaeB`\x82"


def check_complete_image(path: Path, data: bytes) -> None:
    """Raise :class:`DataError` when a JPEG or PNG file ends before its end marker.

    OpenCV decodes a truncated JPEG without an error (the missing rows come back grey), so a
    half-copied frame would otherwise be labelled as if it were real. A JPEG must end with its
    end-of-image marker FFD9 after any trailing padding (zeros, whitespace: some cameras pad a
    frame to its buffer's size, so of any length) is stripped: other bytes after it are refused,
    as an embedded EXIF thumbnail's own FFD9 would otherwise pass a cut file. A PNG must hold
    its IEND chunk (with its CRC) anywhere: IEND is the last chunk, so a cut file lacks it, and
    bytes after it (appended metadata) are ignored, as libpng does. ``data``: the file's bytes."""
    if data[:2] == b"\xff\xd8" and not data.rstrip(b"\x00\r\n\t ").endswith(_JPEG_EOI):
        raise DataError(f"{path}: JPEG is truncated (no end-of-image marker FFD9 at its end); re-copy "
                        "or re-export the frame")
    # searched from the end, where a whole file has it (a forward search reads all of it)
    if data[:8] == b"\x89PNG\r\n\x1a\n" and data.rfind(_PNG_IEND) < 0:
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


def read_probability_png(path: str | Path) -> np.ndarray:
    """Read a ``predict``-stage PNG (uint8, round(probability x 255), one channel) as (H, W)
    float32 probability in [0, 1]. Any other PNG (16-bit, colour) is a :class:`DataError`:
    dividing a 16-bit image by 255 would give "probabilities" up to 257."""
    path = Path(path)
    m = _decode(path, cv2.IMREAD_UNCHANGED, "prediction PNG")
    if m.dtype != np.uint8 or m.ndim != 2:
        kind = f"{m.shape[2]}-channel" if m.ndim == 3 else "single-channel"
        raise DataError(f"{path}: prediction PNG is {kind} {m.dtype}; expected single-channel 8-bit "
                        "(probability x 255, as stages=[predict] writes it): rerun stages=[predict] "
                        "or convert it")
    return m.astype(np.float32) / 255.0


def check_label_size(label: np.ndarray, image: np.ndarray, path: str | Path) -> np.ndarray:
    """``label`` (H, W) returned unchanged when it has ``image``'s (H, W, 3) size; otherwise a
    :class:`DataError` naming ``path`` (a label image is never resized to fit)."""
    if label.shape[:2] != image.shape[:2]:
        raise DataError(f"{path}: label image is {label.shape[1]}x{label.shape[0]} but its camera "
                        f"image is {image.shape[1]}x{image.shape[0]}; write it at the image's size")
    return label


def write_png(path: str | Path, array: np.ndarray, *, rgb: bool = False) -> None:
    """Write a uint8/uint16 array as PNG atomically: (H, W) grey, (H, W, 3) BGR or (H, W, 4)
    BGRA; ``rgb=True`` for (H, W, 3) RGB input.

    Raises ``ValueError`` naming ``path`` for any other dtype or shape (OpenCV would write a
    float or int32 array cast to 8 bits without an error, so probabilities in [0, 1] became a
    black image), :class:`DataError` naming ``path`` when the file cannot be written."""
    array = np.asarray(array)
    channels = (3,) if rgb else (1, 3, 4)
    if array.dtype not in (np.uint8, np.uint16) or array.size == 0 or not (
            array.ndim == 2 and not rgb or array.ndim == 3 and array.shape[2] in channels):
        want = "(H, W, 3) RGB" if rgb else "(H, W), (H, W, 3) or (H, W, 4)"
        raise ValueError(f"{path}: write_png takes a non-empty uint8 or uint16 {want} array; "
                         f"got {array.dtype} {array.shape}")
    arr = cv2.cvtColor(array, cv2.COLOR_RGB2BGR) if rgb else array
    ok, buf = cv2.imencode(".png", arr)
    if not ok:
        raise DataError(f"{path}: could not encode PNG")
    try:
        atomic_write_bytes(path, buf.tobytes())
    except OSError as e:  # disk full, read-only, a folder in the way: one line, not a silent loss
        raise DataError(f"{path}: cannot write PNG ({e.strerror or e}); free space or clear the path") from None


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
    """A short hash of the names, sizes, modification and status-change times and inodes of
    ``paths`` (a missing file counts as -1 for each): one ``stat`` per file, and changed by any
    edit, copy or replacement of a file, also one that keeps its size and mtime (``cp -p``,
    ``rsync -a`` and ``tar`` restore the mtime, but the new file has a new inode and a ctime of
    now, which no user tool can set back). A ``chmod`` or ``chown`` changes the ctime too and
    so relabels the frame: a needless relabel, never a stale label. Reading the files' content
    instead would cost a pass over the drive's data on every run (``bench/fingerprint.py``).
    Returns 16 hex characters."""
    import hashlib

    parts = []
    for p in paths:
        try:
            st = os.stat(p)
            parts.append(f"{p}|{st.st_size}|{st.st_mtime_ns}|{st.st_ctime_ns}|{st.st_ino}")
        except FileNotFoundError:
            parts.append(f"{p}|-1|-1|-1|-1")
    return hashlib.sha1("\n".join(parts).encode()).hexdigest()[:16]
