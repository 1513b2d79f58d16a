"""The ``folder`` adapter: trav's own drive format (see ``docs/folder-format.md``)."""

from __future__ import annotations

from collections.abc import Sequence as Seq
from pathlib import Path

import numpy as np
import yaml

from trav.data import Calib, Frame, Sequence, Trajectory
from trav.datasets.base import Dataset
from trav.datasets.classes import ClassMap
from trav.errors import DataNotFoundError
from trav.io import DataError, read_image, read_mask, read_point_labels, read_scan_raw
from trav.registry import DATASETS

IMAGE_EXTS = (".png", ".jpg", ".jpeg")


def read_yaml(path: Path, what: str) -> dict:
    if not path.is_file():
        raise DataError(f"{path}: {what} not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise DataError(f"{path}: malformed YAML ({e.__class__.__name__}: {e})") from None
    if not isinstance(data, dict):
        raise DataError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def read_calib_yaml(path: Path) -> Calib:
    """Parse a folder-format ``calib.yaml`` (keys K, T_cam_lidar, image_size, dist, lidar_height)."""
    data = read_yaml(path, "calibration file")
    missing = [k for k in ("K", "T_cam_lidar", "image_size") if k not in data]
    if missing:
        raise DataError(f"{path}: calibration misses keys {missing}")
    try:
        return Calib(
            K=np.array(data["K"], dtype=np.float64),
            T_cam_lidar=np.array(data["T_cam_lidar"], dtype=np.float64),
            image_size=tuple(data["image_size"]),
            dist=None if data.get("dist") is None else np.array(data["dist"], dtype=np.float64),
            lidar_height=None if data.get("lidar_height") is None else float(data["lidar_height"]),
        )
    except (ValueError, TypeError) as e:
        raise DataError(f"{path}: malformed calibration: {e}") from None


def write_calib_yaml(path: Path, calib: Calib) -> None:
    from trav.io import atomic_write_text

    data = {
        "K": calib.K.tolist(),
        "T_cam_lidar": calib.T_cam_lidar.tolist(),
        "image_size": list(calib.image_size),
    }
    if calib.dist is not None:
        data["dist"] = calib.dist.tolist()
    if calib.lidar_height is not None:
        data["lidar_height"] = float(calib.lidar_height)
    atomic_write_text(path, yaml.safe_dump(data, sort_keys=False))


def read_table(path: Path, what: str) -> list[list[str]]:
    """Whitespace-separated rows of a text file, comments (#) and blank lines dropped."""
    if not path.is_file():
        raise DataError(f"{path}: {what} not found")
    rows = []
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            rows.append(line.split())
    return rows


def read_poses(path: Path, timestamps: np.ndarray) -> Trajectory:
    """Read ``poses.txt``: 8-column TUM rows (any rate) or 12-column rows, one per frame."""
    rows = read_table(path, "poses file")
    widths = {len(r) for r in rows}
    if len(widths) > 1:
        raise DataError(f"{path}: rows have different column counts {sorted(widths)}")
    try:
        arr = np.array(rows, dtype=np.float64)
    except ValueError:
        raise DataError(f"{path}: non-numeric value in poses file") from None
    if len(arr) == 0:
        raise DataError(f"{path}: poses file is empty")
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{path}: poses contain NaN or inf")
    if arr.shape[1] == 8:
        try:
            return Trajectory.from_tum(arr)
        except ValueError as e:
            raise DataError(f"{path}: {e}") from None
    if arr.shape[1] == 12:
        if len(arr) != len(timestamps):
            raise DataError(
                f"{path}: {len(arr)} poses for {len(timestamps)} frames; a 12-column poses file "
                "needs exactly one row-major 3x4 pose per frame (or use the 8-column TUM format "
                "with timestamps)"
            )
        poses = np.tile(np.eye(4), (len(arr), 1, 1))
        poses[:, :3, :4] = arr.reshape(-1, 3, 4)
        return Trajectory(timestamps, poses)
    raise DataError(
        f"{path}: {arr.shape[1]} columns per row; expected 8 (TUM: t tx ty tz qx qy qz qw) "
        "or 12 (row-major 3x4 per frame)"
    )


@DATASETS.register("folder")
class FolderDataset(Dataset):
    """A dataset in trav's ``folder`` format (``docs/folder-format.md``).

    Args:
        root: the folder holding one sub-folder per sequence (and optional ``splits.yaml``,
            ``classes.yaml``).
        split: split -> sequence names; defaults to ``<root>/splits.yaml``.
        sequences: restrict every split to these sequences.
        traversable_classes, ignore_classes: class names mapped to 1 / 255 for GT derived from
            ``classes/`` images; default from ``classes.yaml``.
    """

    def __init__(
        self,
        *,
        root: str,
        split: dict | None = None,
        sequences: Seq[str] | None = None,
        traversable_classes: Seq[str] | None = None,
        ignore_classes: Seq[str] | None = None,
    ):
        rootp = Path(root)
        if not rootp.is_dir():
            raise DataNotFoundError(f"{rootp}: dataset root not found (config key dataset.root)")
        if split is None and (rootp / "splits.yaml").is_file():
            split = read_yaml(rootp / "splits.yaml", "splits file")
        super().__init__(root=str(rootp), split=split, sequences=sequences)
        self.class_names: dict[int, str] = {}
        self.class_map: ClassMap | None = None
        classes_file = rootp / "classes.yaml"
        if classes_file.is_file():
            cls = read_yaml(classes_file, "classes file")
            self.class_names = {int(k): str(v) for k, v in (cls.get("names") or {}).items()}
            trav = traversable_classes if traversable_classes is not None else cls.get("traversable", [])
            ign = ignore_classes if ignore_classes is not None else cls.get("ignore", [])
            try:
                self.class_map = ClassMap(self.class_names, trav, ign)
            except ValueError as e:
                raise DataError(f"{classes_file}: {e}") from None

    def available_sequences(self) -> list[str]:
        root = Path(self.root)
        return sorted(p.name for p in root.iterdir() if (p / "frames.txt").is_file())

    def load_sequence(self, name: str) -> Sequence:
        seq_dir = Path(self.root) / name
        calib = read_calib_yaml(seq_dir / "calib.yaml")
        rows = read_table(seq_dir / "frames.txt", "frame list")
        if not rows:
            raise DataError(f"{seq_dir / 'frames.txt'}: no frames listed")
        try:
            frame_ids = [r[0] for r in rows]
            stamps = np.array([float(r[1]) for r in rows])
        except (IndexError, ValueError):
            raise DataError(
                f"{seq_dir / 'frames.txt'}: each line must be '<frame_id> <timestamp_seconds>'"
            ) from None
        traj = read_poses(seq_dir / "poses.txt", stamps) if (seq_dir / "poses.txt").is_file() else None
        images = {p.stem: p for p in (seq_dir / "images").glob("*") if p.suffix.lower() in IMAGE_EXTS}
        missing = [f for f in frame_ids if f not in images]
        if missing:
            raise DataError(
                f"{seq_dir / 'images'}: no image for {len(missing)} listed frames (first: {missing[0]})"
            )
        seq = Sequence(name, calib, frame_ids, stamps, traj, loader=lambda i: None, meta={})
        seq.loader = lambda i: self._load_frame(seq, seq_dir, images[frame_ids[i]], i)
        seq.meta["class_names"] = self.class_names
        return seq

    def _load_frame(self, seq: Sequence, seq_dir: Path, image_path: Path, i: int) -> Frame:
        fid = seq.frame_ids[i]
        image = read_image(image_path)
        if image.shape[1::-1] != seq.calib.image_size:
            raise DataError(
                f"{image_path}: image is {image.shape[1]}x{image.shape[0]} but calib.yaml says "
                f"image_size {list(seq.calib.image_size)}"
            )
        scan_path = seq_dir / "lidar" / f"{fid}.bin"
        raw = read_scan_raw(scan_path)
        if not np.all(np.isfinite(raw)):
            raise DataError(f"{scan_path}: scan contains NaN or inf values")
        keep = np.any(raw[:, :3] != 0, axis=1)
        if not keep.any():
            raise DataError(f"{scan_path}: scan has no valid points (empty or all zeros)")
        point_classes = None
        pc_path = seq_dir / "point_classes" / f"{fid}.label"
        if pc_path.is_file():
            point_classes = read_point_labels(pc_path, len(raw))[keep]
        pixel_classes = None
        cls_path = seq_dir / "classes" / f"{fid}.png"
        if cls_path.is_file():
            pixel_classes = read_mask(cls_path)
        gt = None
        gt_path = seq_dir / "gt" / f"{fid}.png"
        if gt_path.is_file():
            gt = read_mask(gt_path).astype(np.uint8)
        elif pixel_classes is not None and self.class_map is not None:
            gt = self.class_map(pixel_classes)
        return Frame(
            image=image,
            points=np.ascontiguousarray(raw[keep]),
            calib=seq.calib,
            pose=seq.poses[i] if seq.pose_valid[i] else None,
            timestamp=float(seq.timestamps[i]),
            sequence=seq.name,
            index=i,
            frame_id=fid,
            gt=gt,
            pixel_classes=pixel_classes,
            point_classes=point_classes,
        )
