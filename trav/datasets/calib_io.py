"""Small parsers shared by the published-dataset adapters (RELLIS-3D, KITTI-360).

Every reader raises :class:`trav.io.DataError` whose message starts with the file's path, as
the rest of :mod:`trav.io` does.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from trav.io import DataError, drop_no_returns, read_point_labels, read_scan_raw


def find_file(name: str, dirs: Iterable[str | Path], what: str) -> Path:
    """The first ``<dir>/<name>`` that exists, in the order given.

    Raises :class:`DataError` listing every place looked when none has it, so a user with
    the calibration in an unexpected tree sees where to put it (or which key to set)."""
    looked: list[str] = []
    for d in dirs:
        p = Path(d) / name
        if str(p) in looked:
            continue
        if p.is_file():
            return p
        looked.append(str(p))
    raise DataError(f"{what} {name!r} not found; looked in: " + ", ".join(looked))


def unique_dirs(dirs: Iterable[str | Path | None]) -> list[Path]:
    """Drop ``None`` and duplicates (after resolving), keeping order."""
    out: list[Path] = []
    seen: set[str] = set()
    for d in dirs:
        if d is None:
            continue
        key = str(Path(d).resolve())
        if key not in seen:
            seen.add(key)
            out.append(Path(d))
    return out


def to_4x4(m: np.ndarray) -> np.ndarray:
    """(3, 4) or (12,) row-major rigid transform -> (4, 4) float64 with last row [0 0 0 1]."""
    out = np.eye(4)
    out[:3, :4] = np.asarray(m, dtype=np.float64).reshape(3, 4)
    return out


def batch_to_4x4(rows: np.ndarray) -> np.ndarray:
    """(T, 12) row-major 3x4 transforms -> (T, 4, 4) float64."""
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, 12)
    out = np.tile(np.eye(4), (len(rows), 1, 1))
    out[:, :3, :4] = rows.reshape(-1, 3, 4)
    return out


def quat_trans_to_matrix(q_wxyz: Iterable[float], t_xyz: Iterable[float]) -> np.ndarray:
    """(4, 4) float64 from a unit quaternion ``(w, x, y, z)`` and a translation ``(x, y, z)``."""
    from scipy.spatial.transform import Rotation

    w, x, y, z = (float(v) for v in q_wxyz)
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()  # scipy wants scalar-last
    out[:3, 3] = [float(v) for v in t_xyz]
    return out


def read_numeric_rows(path: str | Path, ncols: int, what: str) -> np.ndarray:
    """A whitespace-separated text table with exactly ``ncols`` numbers per non-empty line.

    Returns (R, ncols) float64 (R may be 0). Lines starting with ``#`` are comments."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: {what} not found")
    rows: list[list[float]] = []
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) != ncols:
            raise DataError(f"{path}:{lineno}: {what} line has {len(parts)} values, expected {ncols}")
        try:
            rows.append([float(v) for v in parts])
        except ValueError:
            raise DataError(f"{path}:{lineno}: {what} line is not numeric: {s[:80]!r}") from None
    arr = np.asarray(rows, dtype=np.float64).reshape(-1, ncols)
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{path}: {what} contains NaN or inf")
    return arr


def read_keyed_numbers(path: str | Path) -> dict[str, np.ndarray]:
    """KITTI-style ``key: n1 n2 ...`` lines -> ``{key: (n,) float64}``.

    Lines whose values are not all numbers (e.g. ``calib_time: 09-Jan-2012 13:57:47``) are
    skipped, as the KITTI devkits do."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: calibration file not found")
    out: dict[str, np.ndarray] = {}
    for line in path.read_text().splitlines():
        if ":" not in line:
            continue
        key, _, vals = line.partition(":")
        try:
            out[key.strip()] = np.array([float(v) for v in vals.split()], dtype=np.float64)
        except ValueError:
            continue
    return out


def keyed_matrix(table: dict[str, np.ndarray], key: str, n: int, path: str | Path) -> np.ndarray:
    """``table[key]`` checked to hold ``n`` numbers; DataError naming ``path`` otherwise."""
    if key not in table:
        raise DataError(f"{path}: no '{key}:' line (has: {', '.join(sorted(table)) or 'none'})")
    v = table[key]
    if v.size != n:
        raise DataError(f"{path}: '{key}:' has {v.size} numbers, expected {n}")
    return v


def read_kitti_timestamps(path: str | Path) -> np.ndarray:
    """KITTI timestamps (``YYYY-MM-DD HH:MM:SS.nnnnnnnnn`` per line) -> (F,) float64 seconds
    since the Unix epoch (nanoseconds kept through ``datetime64[ns]``; float64 then holds
    them to ~0.2 microseconds)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: timestamps file not found")
    lines = [s.strip() for s in path.read_text().splitlines() if s.strip()]
    try:
        ns = np.array([np.datetime64(s.replace(" ", "T"), "ns") for s in lines], dtype="datetime64[ns]")
    except ValueError as e:
        raise DataError(f"{path}: not KITTI timestamps 'YYYY-MM-DD HH:MM:SS.fffffffff' ({e})") from None
    return ns.astype(np.int64).astype(np.float64) * 1e-9


def read_scan_with_labels(
    bin_path: str | Path, label_path: str | Path | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """A KITTI-style scan with its optional SemanticKITTI-style per-record labels.

    Returns ``(points (N, 4) float32 x,y,z,intensity in the LiDAR frame, classes (N,) int32 or
    None)`` with the no-return records (NaN/inf or x=y=z=0, :func:`trav.io.returns_mask`)
    removed from both, so the labels stay aligned with the kept points. ``label_path`` that
    does not exist gives ``None`` labels. Raises :class:`DataError` (naming the file) for a
    truncated scan or a label count that differs from the record count. A scan with no valid
    point gives (0, 4) points: the frame is still predicted; the label stage skips it.
    """
    raw = read_scan_raw(bin_path)
    points, keep = drop_no_returns(raw, bin_path, allow_empty=True)
    classes = None
    if label_path is not None and Path(label_path).is_file():
        classes = read_point_labels(label_path, n_points=len(raw))[keep]
    return points, classes
