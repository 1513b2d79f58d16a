"""The ``folder`` adapter: trav's own drive format (see ``docs/folder-format.md``)."""

from __future__ import annotations

import logging
from collections.abc import Sequence as Seq
from pathlib import Path

import numpy as np
import yaml

from trav.data import Calib, Frame, Sequence, Trajectory
from trav.datasets.base import Dataset
from trav.datasets.classes import ClassMap
from trav.errors import DataNotFoundError
from trav.io import (
    DEFAULT_LIDAR_FIELDS,
    DataError,
    check_label_size,
    check_lidar_fields,
    drop_no_returns,
    read_image,
    read_mask,
    read_point_labels,
    read_scan_raw,
)
from trav.registry import DATASETS

IMAGE_EXTS = (".png", ".jpg", ".jpeg")
GT_VALUES = (0, 1, 255)  # traversable no / yes / ignore
log = logging.getLogger("trav.datasets.folder")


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
    """Parse a folder-format ``calib.yaml`` (keys K, T_cam_lidar, image_size; optional dist,
    distortion_model, lidar_height, T_base_lidar: docs/folder-format.md)."""
    return calib_from_dict(read_yaml(path, "calibration file"), path)


def calib_from_dict(data: dict, path: Path) -> Calib:
    """:class:`Calib` from a parsed ``calib.yaml`` mapping (``path`` names it in errors)."""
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
            T_base_lidar=None if data.get("T_base_lidar") is None
            else np.array(data["T_base_lidar"], dtype=np.float64),
            distortion_model=str(data.get("distortion_model") or "plumb_bob"),
        )
    except (ValueError, TypeError) as e:
        raise DataError(f"{path}: malformed calibration: {e}") from None


def lidar_fields_from_dict(data: dict, path: Path) -> tuple[str, ...]:
    """The scan files' float32 columns in order: ``calib.yaml``'s ``lidar_fields`` (e.g.
    ``[x, y, z, intensity, ring]``), default x, y, z, intensity."""
    if data.get("lidar_fields") is None:
        return DEFAULT_LIDAR_FIELDS
    return check_lidar_fields(data["lidar_fields"], f"{path}: lidar_fields")


def write_calib_yaml(path: Path, calib: Calib) -> None:
    from trav.io import atomic_write_text

    data = {
        "K": calib.K.tolist(),
        "T_cam_lidar": calib.T_cam_lidar.tolist(),
        "image_size": list(calib.image_size),
    }
    if calib.dist is not None:
        data["dist"] = calib.dist.tolist()
    if calib.distortion_model != "plumb_bob":
        data["distortion_model"] = calib.distortion_model
    if calib.lidar_height is not None:
        data["lidar_height"] = float(calib.lidar_height)
    if calib.T_base_lidar is not None:
        data["T_base_lidar"] = calib.T_base_lidar.tolist()
    atomic_write_text(path, yaml.safe_dump(data, sort_keys=False))


def read_ego_mask(path: Path, image_size: tuple[int, int]) -> np.ndarray:
    """``<seq>/ego_mask.png`` -> (H, W) bool, True on the robot's own body.

    A single-channel PNG of the camera's size ``image_size`` (W, H): 255 where the image shows
    the robot (bumper, tracks, bonnet), 0 elsewhere. Raises :class:`DataError` naming the file
    for another size or another value."""
    m = read_mask(path)
    if m.shape[::-1] != tuple(image_size):
        raise DataError(f"{path}: ego mask is {m.shape[1]}x{m.shape[0]} but calib.yaml says "
                        f"image_size {list(image_size)}; draw it on a frame of this camera")
    bad = np.setdiff1d(np.unique(m), [0, 255])
    if len(bad):
        raise DataError(f"{path}: ego mask values must be 0 (scene) or 255 (robot body), found "
                        f"{bad[:5].tolist()}; save it without anti-aliasing (threshold at 128)")
    return m == 255


def read_numbered_table(path: Path, what: str) -> list[tuple[int, list[str]]]:
    """Whitespace-separated rows of a text file, comments (#) and blank lines dropped, each
    row with its 1-based line number in the file; ``what`` names the file in the error when
    it is missing."""
    if not path.is_file():
        raise DataError(f"{path}: {what} not found")
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if line:
            rows.append((n, line.split()))
    return rows


def read_poses(path: Path, timestamps: np.ndarray, max_gap_s: float | None = None) -> Trajectory:
    """Read ``poses.txt``: 8-column TUM rows (any rate) or 12-column rows, one per frame.

    ``max_gap_s``: frames inside a longer gap between two poses get no pose (a warning names
    the file and the gaps); ``None`` interpolates across any gap."""
    traj = _read_poses(path, timestamps)
    traj.max_gap_s = None if max_gap_s is None else float(max_gap_s)
    gaps = traj.gaps()
    if len(gaps):
        longest = int(np.argmax(gaps[:, 1] - gaps[:, 0]))
        log.warning("%s: %d gap(s) between poses longer than dataset.max_pose_gap_s=%g s (longest "
                    "%.2f s from t=%.3f s); frames inside them get no pose and are not labelled",
                    path, len(gaps), max_gap_s, gaps[longest, 1] - gaps[longest, 0], gaps[longest, 0])
    return traj


def _read_poses(path: Path, timestamps: np.ndarray) -> Trajectory:
    numbered = read_numbered_table(path, "poses file")
    rows = [r for _, r in numbered]
    lines = [n for n, _ in numbered]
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
        back = np.flatnonzero(np.diff(arr[:, 0]) <= 0)
        if len(back):
            b = int(back[0]) + 1
            how = "repeats" if arr[b, 0] == arr[b - 1, 0] else "goes back from"
            raise DataError(f"{path}: line {lines[b]}: stamp {arr[b, 0]:.6f} s {how} line {lines[b - 1]}'s "
                            f"{arr[b - 1, 0]:.6f} s ({len(back)} such rows); TUM rows must be sorted by time "
                            "with no duplicates (sort the file, drop repeated rows)")
        qn = np.linalg.norm(arr[:, 4:8], axis=1)
        zero = np.flatnonzero(qn < 1e-9)
        if len(zero):
            raise DataError(f"{path}: line {lines[zero[0]]}: quaternion qx qy qz qw is all zeros, not a rotation "
                            f"({len(zero)} such rows); write the pose's real orientation (identity: 0 0 0 1)")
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
        try:
            return Trajectory(timestamps, poses)
        except ValueError as e:
            raise DataError(f"{path}: {e}") from None
    raise DataError(
        f"{path}: {arr.shape[1]} columns per row; expected 8 (TUM: t tx ty tz qx qy qz qw) "
        "or 12 (row-major 3x4 per frame)"
    )


def frame_images(images_dir: Path) -> dict[str, Path]:
    """``images/`` as frame id (file stem) -> path, for PNG and JPEG files. Two files of one
    frame id (``000001.png`` beside ``000001.jpg``) are a :class:`DataError` naming both, not
    a pick by directory order."""
    found: dict[str, Path] = {}
    for p in sorted(images_dir.glob("*")):
        if p.suffix.lower() not in IMAGE_EXTS:
            continue
        if p.stem in found:
            raise DataError(f"{images_dir}: frame {p.stem} has two images, {found[p.stem].name} and "
                            f"{p.name}; keep one (trav cannot tell which is the frame)")
        found[p.stem] = p
    return found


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
        max_pose_gap_s: frames inside a gap between poses longer than this get no pose
            (``None``: interpolate across any gap).
    """

    def __init__(
        self,
        *,
        root: str,
        split: dict | None = None,
        sequences: Seq[str] | None = None,
        traversable_classes: Seq[str] | None = None,
        ignore_classes: Seq[str] | None = None,
        max_pose_gap_s: float | None = None,
    ):
        rootp = Path(root)
        self.max_pose_gap_s = None if max_pose_gap_s is None else float(max_pose_gap_s)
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
        calib_path = seq_dir / "calib.yaml"
        calib_data = read_yaml(calib_path, "calibration file")
        calib = calib_from_dict(calib_data, calib_path)
        fields = lidar_fields_from_dict(calib_data, calib_path)
        frames_path = seq_dir / "frames.txt"
        numbered = read_numbered_table(frames_path, "frame list")
        if not numbered:
            raise DataError(f"{frames_path}: no frames listed")
        rows = [r for _, r in numbered]
        try:
            frame_ids = [r[0] for r in rows]
            stamps = np.array([float(r[1]) for r in rows])
        except (IndexError, ValueError):
            raise DataError(f"{frames_path}: each line must be '<frame_id> <timestamp_seconds>'") from None
        first_line: dict[str, int] = {}
        for (line, _), fid in zip(numbered, frame_ids, strict=True):
            if fid in first_line:
                raise DataError(f"{frames_path}: line {line}: frame id {fid} is listed twice (first on "
                                f"line {first_line[fid]}); each frame id names one image and one scan")
            first_line[fid] = line
        bad = np.flatnonzero(np.diff(stamps) <= 0)
        if len(bad):
            b = int(bad[0]) + 1
            raise DataError(
                f"{frames_path}: timestamps must be strictly increasing; frame {frame_ids[b]} "
                f"at {stamps[b]} s follows frame {frame_ids[b - 1]} at {stamps[b - 1]} s "
                f"({len(bad)} such frames); fix the clock or drop the duplicate frames"
            )
        poses_path = seq_dir / "poses.txt"
        traj = read_poses(poses_path, stamps, self.max_pose_gap_s) if poses_path.is_file() else None
        images = frame_images(seq_dir / "images")
        missing = [f for f in frame_ids if f not in images]
        if missing:
            raise DataError(
                f"{seq_dir / 'images'}: no image for {len(missing)} listed frames (first: {missing[0]})"
            )
        shared = [seq_dir / "calib.yaml", seq_dir / "frames.txt", poses_path, seq_dir / "ego_mask.png"]

        def inputs(i: int) -> list[Path]:  # what a frame's label is made from (store fingerprint)
            return [*shared, images[frame_ids[i]], seq_dir / "lidar" / f"{frame_ids[i]}.bin"]

        ego_path = seq_dir / "ego_mask.png"
        ego = read_ego_mask(ego_path, calib.image_size) if ego_path.is_file() else None
        seq = Sequence(name, calib, frame_ids, stamps, traj, loader=lambda i: None, meta={}, inputs=inputs)
        seq.loader = lambda i: self._load_frame(seq, seq_dir, images[frame_ids[i]], i, ego, fields)
        seq.meta["class_names"] = self.class_names
        seq.meta["ego_mask_share"] = 0.0 if ego is None else float(ego.mean())
        return seq

    def _load_frame(self, seq: Sequence, seq_dir: Path, image_path: Path, i: int,
                    ego: np.ndarray | None = None, fields=DEFAULT_LIDAR_FIELDS) -> Frame:
        fid = seq.frame_ids[i]
        image = read_image(image_path)
        if image.shape[1::-1] != seq.calib.image_size:
            raise DataError(
                f"{image_path}: image is {image.shape[1]}x{image.shape[0]} but calib.yaml says "
                f"image_size {list(seq.calib.image_size)}"
            )
        scan_path = seq_dir / "lidar" / f"{fid}.bin"
        raw = read_scan_raw(scan_path, fields)
        # an empty scan is a frame with 0 points: predict runs it on the image alone (counted),
        # the label stage records it as skipped (a label needs the LiDAR)
        points, keep = drop_no_returns(raw, scan_path, allow_empty=True)
        point_classes = None
        pc_path = seq_dir / "point_classes" / f"{fid}.label"
        if pc_path.is_file():
            point_classes = read_point_labels(pc_path, len(raw))[keep]
        pixel_classes = None
        cls_path = seq_dir / "classes" / f"{fid}.png"
        if cls_path.is_file():
            pixel_classes = check_label_size(read_mask(cls_path), image, cls_path)
        gt = None
        gt_path = seq_dir / "gt" / f"{fid}.png"
        if gt_path.is_file():
            gt = check_label_size(read_mask(gt_path), image, gt_path)
            odd = np.setdiff1d(np.unique(gt), GT_VALUES)
            if len(odd):
                raise DataError(f"{gt_path}: GT values must be 0 (not traversable), 1 (traversable) or "
                                f"255 (ignore); found {odd[:5].tolist()}")
            gt = gt.astype(np.uint8)
        elif pixel_classes is not None and self.class_map is not None:
            gt = self.class_map(pixel_classes)
        if gt is not None and ego is not None and gt.shape == ego.shape:
            gt = np.where(ego, np.uint8(255), gt).astype(np.uint8)  # the robot's body: ignored
        return Frame(
            image=image,
            points=points,
            calib=seq.calib,
            pose=seq.poses[i] if seq.pose_valid[i] else None,
            timestamp=float(seq.timestamps[i]),
            sequence=seq.name,
            index=i,
            frame_id=fid,
            gt=gt,
            pixel_classes=pixel_classes,
            point_classes=point_classes,
            ego_mask=ego,
            no_returns=int(len(raw) - len(points)),
        )
