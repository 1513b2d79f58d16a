"""KITTI-360 (Liao et al., TPAMI 2022), read as published.

Layout under ``root``::

    data_2d_raw/<drive>/image_00/data_rect/{frame:010d}.png      rectified left camera
    data_2d_raw/<drive>/image_00/timestamps.txt                  optional, line k = frame k
    data_3d_raw/<drive>/velodyne_points/data/{frame:010d}.bin    Velodyne HDL-64E scan
    data_3d_raw/<drive>/velodyne_points/timestamps.txt           optional
    data_poses/<drive>/poses.txt      optional: "frame r11 r12 r13 t1 ... t3" IMU -> world
    data_2d_semantics/train/<drive>/image_00/semantic/{frame:010d}.png   optional label ids
    calibration/calib_cam_to_pose.txt   "image_00: 12 numbers" (unrectified cam0 -> IMU/pose)
    calibration/calib_cam_to_velo.txt   12 numbers (unrectified cam0 -> Velodyne)
    calibration/perspective.txt         P_rect_00 (3x4), R_rect_00 (3x3), S_rect_00 (W H)

Frames are the image indices that have a scan. Geometry (``T_a_b`` maps b -> a)::

    T_cam_lidar   = R_rect_00 @ inv(calib_cam_to_velo)          velodyne -> rectified cam0
    T_world_lidar = T_world_pose @ calib_cam_to_pose[image_00] @ inv(calib_cam_to_velo)
"""

from __future__ import annotations

from collections.abc import Sequence as Seq
from pathlib import Path

import numpy as np

from trav.data import Calib, Frame, Sequence, Trajectory
from trav.datasets.base import Dataset
from trav.datasets.calib_io import (
    batch_to_4x4,
    find_file,
    keyed_matrix,
    read_keyed_numbers,
    read_kitti_timestamps,
    read_numeric_rows,
    read_scan_with_labels,
    to_4x4,
    unique_dirs,
)
from trav.datasets.classes import ClassMap
from trav.io import DataError, check_label_size, read_image, read_mask
from trav.registry import DATASETS

#: KITTI-360 semantic label ids (``kitti360scripts/helpers/labels.py``, cityscapes-style ids
#: 0-33 plus KITTI-360's own 34-44; "license plate" has id -1 and never appears in images).
KITTI360_CLASSES: dict[int, str] = dict(enumerate([
    "unlabeled", "ego vehicle", "rectification border", "out of roi", "static", "dynamic",
    "ground", "road", "sidewalk", "parking", "rail track", "building", "wall", "fence",
    "guard rail", "bridge", "tunnel", "pole", "polegroup", "traffic light", "traffic sign",
    "vegetation", "terrain", "sky", "person", "rider", "car", "truck", "bus", "caravan",
    "trailer", "train", "motorcycle", "bicycle", "garage", "gate", "stop", "smallpole", "lamp",
    "trash bin", "vending machine", "box", "unknown construction", "unknown vehicle",
    "unknown object",
]))  # fmt: skip

CAMERA = "image_00"


def _drive_name(name: str) -> str:
    return f"2013_05_28_drive_{int(name):04d}_sync" if name.isdigit() else name


def _drive_paths(root: Path, drive: str) -> dict[str, Path]:
    return {
        "images": root / "data_2d_raw" / drive / CAMERA / "data_rect",
        "image_times": root / "data_2d_raw" / drive / CAMERA / "timestamps.txt",
        "scans": root / "data_3d_raw" / drive / "velodyne_points" / "data",
        "scan_times": root / "data_3d_raw" / drive / "velodyne_points" / "timestamps.txt",
        "poses": root / "data_poses" / drive / "poses.txt",
        "semantic": root / "data_2d_semantics" / "train" / drive / CAMERA / "semantic",
    }


@DATASETS.register("kitti360")
class Kitti360Dataset(Dataset):
    """KITTI-360 urban drives (rectified camera_00 + Velodyne HDL-64E).

    Args:
        root: the KITTI-360 root (holding ``data_2d_raw/``, ``data_3d_raw/``, ...).
        calib_root: folder holding the three calibration files; ``None`` -> ``root/calibration``
            (when given, ``root/calibration`` is still tried after it).
        split: split -> drive folder names (``2013_05_28_drive_0000_sync``, ...).
        sequences: override every split with these drives.
        traversable_classes / ignore_classes: label names mapped to 1 / 255 in ``gt``.
        frame_rate: Hz used for timestamps (``frame / frame_rate``) when a drive has no
            timestamps file (KITTI-360 records at 10 Hz).
        max_pose_gap_s: frames inside a longer gap between posed frames get no pose
            (``None``: interpolate across any gap; KITTI-360 leaves out the poses of frames
            where the car stands still, so most of its gaps are standstills).
    """

    def __init__(
        self,
        *,
        root: str,
        calib_root: str | None = None,
        split: dict[str, Seq[str]] | None = None,
        sequences: Seq[str] | None = None,
        traversable_classes: Seq[str] = ("road",),
        ignore_classes: Seq[str] = ("unlabeled", "ego vehicle", "rectification border", "out of roi", "sky"),
        frame_rate: float = 10.0,
        max_pose_gap_s: float | None = None,
    ):
        super().__init__(root=root, split=split, sequences=sequences)
        self.max_pose_gap_s = None if max_pose_gap_s is None else float(max_pose_gap_s)
        self.calib_root = None if calib_root in (None, "") else str(calib_root)
        self.class_map = ClassMap(KITTI360_CLASSES, traversable_classes, ignore_classes)
        self.frame_rate = float(frame_rate)

    def canonical_name(self, name) -> str:
        """A bare drive number ("9" or 9) -> "2013_05_28_drive_0009_sync"."""
        return _drive_name(str(name))

    def available_sequences(self) -> list[str]:
        d = Path(self.root) / "data_2d_raw"
        if not d.is_dir():
            raise DataError(f"{d}: not found; dataset.root must be the KITTI-360 root folder")
        return sorted(p.name for p in d.iterdir() if (p / CAMERA / "data_rect").is_dir())

    def calib_dirs(self) -> list[Path]:
        return unique_dirs([self.calib_root, Path(self.root) / "calibration"])

    def load_calib(self) -> tuple[Calib, np.ndarray]:
        """``(Calib of rectified camera_00, (4, 4) T_pose_lidar)`` from the calibration files."""
        dirs = self.calib_dirs()
        persp_path = find_file("perspective.txt", dirs, "KITTI-360 calibration")
        velo_path = find_file("calib_cam_to_velo.txt", dirs, "KITTI-360 calibration")
        pose_path = find_file("calib_cam_to_pose.txt", dirs, "KITTI-360 calibration")
        persp = read_keyed_numbers(persp_path)
        P = keyed_matrix(persp, "P_rect_00", 12, persp_path).reshape(3, 4)
        R_rect = np.eye(4)
        R_rect[:3, :3] = keyed_matrix(persp, "R_rect_00", 9, persp_path).reshape(3, 3)
        W, H = keyed_matrix(persp, "S_rect_00", 2, persp_path)
        velo = read_numeric_rows(velo_path, 12, "camera_00 -> velodyne 3x4")
        if len(velo) != 1:
            raise DataError(f"{velo_path}: expected one line of 12 numbers, found {len(velo)} lines")
        T_velo_cam = to_4x4(velo[0])
        T_pose_cam = to_4x4(keyed_matrix(read_keyed_numbers(pose_path), CAMERA, 12, pose_path))
        K = P[:, :3].copy()
        # P = K [I | b]: a nonzero 4th column (other cameras' baselines) is a shift of the
        # rectified frame; camera_00's is zero, kept general for correctness.
        shift = np.eye(4)
        shift[:3, 3] = np.linalg.solve(K, P[:, 3])
        T_cam_velo = np.linalg.inv(T_velo_cam)
        try:
            calib = Calib(K=K, T_cam_lidar=shift @ R_rect @ T_cam_velo, image_size=(int(W), int(H)))
        except ValueError as e:
            raise DataError(f"{persp_path} / {velo_path}: {e}") from None
        return calib, T_pose_cam @ T_cam_velo

    def _timestamps(self, paths: dict[str, Path], needed: int) -> tuple[np.ndarray, str]:
        """(>= needed,) float64 seconds indexed by frame, and where they came from."""
        for key in ("image_times", "scan_times"):
            if paths[key].is_file():
                t = read_kitti_timestamps(paths[key])
                if len(t) < needed:
                    raise DataError(f"{paths[key]}: {len(t)} timestamps but frame {needed - 1} is needed")
                return t, str(paths[key])
        return np.arange(needed) / self.frame_rate, f"frame index / {self.frame_rate:g} Hz"

    def load_sequence(self, name: str) -> Sequence:
        root = Path(self.root)
        paths = _drive_paths(root, name)
        if not paths["images"].is_dir():
            raise DataError(f"{paths['images']}: image folder not found")
        imgs = {int(p.stem) for p in paths["images"].glob("*.png") if p.stem.isdigit()}
        scans = {int(p.stem) for p in paths["scans"].glob("*.bin") if p.stem.isdigit()}
        idx = np.array(sorted(imgs & scans), dtype=np.int64)
        if len(idx) == 0:
            raise DataError(
                f"{paths['images']}: none of {len(imgs)} images has a scan in {paths['scans']} "
                f"({len(scans)} found)"
            )
        calib, T_pose_lidar = self.load_calib()
        pose_rows = (read_numeric_rows(paths["poses"], 13, "pose (frame + row-major 3x4)")
                     if paths["poses"].is_file() else np.zeros((0, 13)))  # fmt: skip
        pose_frames = pose_rows[:, 0].astype(np.int64)
        if np.any(pose_rows[:, 0] != pose_frames) or np.any(np.diff(pose_frames) <= 0):
            raise DataError(f"{paths['poses']}: frame indices must be increasing integers")
        needed = int(max(idx.max(), pose_frames.max(initial=0))) + 1
        all_times, time_src = self._timestamps(paths, needed)
        times = all_times[idx]
        if np.any(np.diff(times) <= 0):
            raise DataError(f"{time_src}: timestamps are not strictly increasing over the frames")
        trajectory = None
        if len(pose_rows):
            # Only frames where the car moved have a pose; the Sequence interpolates between
            # posed frames and marks frames outside their span pose_valid=False.
            pose_times = all_times[pose_frames]
            if np.any(np.diff(pose_times) <= 0):
                raise DataError(f"{time_src}: timestamps are not strictly increasing over the posed frames")
            T_world_lidar = batch_to_4x4(pose_rows[:, 1:]) @ T_pose_lidar
            try:
                trajectory = Trajectory(pose_times, T_world_lidar, max_gap_s=self.max_pose_gap_s)
            except ValueError as e:
                raise DataError(f"{paths['poses']}: {e}") from None
        frame_ids = [f"{i:010d}" for i in idx]
        cmap = self.class_map
        seq: Sequence

        def loader(i: int) -> Frame:
            fid = frame_ids[i]
            image = read_image(paths["images"] / f"{fid}.png")
            if image.shape[1::-1] != calib.image_size:
                raise DataError(
                    f"{paths['images'] / (fid + '.png')}: size {image.shape[1::-1]} != S_rect_00 {calib.image_size}"
                )
            scan_path = paths["scans"] / f"{fid}.bin"
            points, _ = read_scan_with_labels(scan_path)
            sem = paths["semantic"] / f"{fid}.png"
            pix = check_label_size(read_mask(sem), image, sem) if sem.is_file() else None
            return Frame(
                image=image, points=points, calib=calib,
                pose=seq.poses[i].copy() if seq.pose_valid[i] else None,
                timestamp=float(times[i]), sequence=name, index=i, frame_id=fid,
                gt=cmap(pix) if pix is not None else None, pixel_classes=pix, point_classes=None,
                no_returns=scan_path.stat().st_size // 16 - len(points),
            )  # fmt: skip

        dirs = self.calib_dirs()
        shared = [paths["poses"], paths["image_times"], paths["scan_times"],
                  *(find_file(f, dirs, "KITTI-360 calibration")
                    for f in ("perspective.txt", "calib_cam_to_velo.txt", "calib_cam_to_pose.txt"))]

        def inputs(i: int) -> list[Path]:  # what frame i's label is made from (store fingerprint)
            return [*shared, paths["images"] / f"{frame_ids[i]}.png", paths["scans"] / f"{frame_ids[i]}.bin"]

        seq = Sequence(
            name=name, calib=calib, frame_ids=frame_ids, timestamps=times, trajectory=trajectory,
            loader=loader, inputs=inputs,
            meta={"dataset": "kitti360", "scene": "urban", "class_names": dict(KITTI360_CLASSES),
                  "timestamp_source": time_src, "posed_frames": len(pose_rows)},
        )  # fmt: skip
        return seq
