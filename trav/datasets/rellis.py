"""RELLIS-3D (Jiang et al., ICRA 2021), read exactly as its downloads unpack.

Layout (``root`` is the folder holding ``Rellis-3D/``, or ``Rellis-3D/`` itself)::

    Rellis-3D/<seq>/pylon_camera_node/frame{idx:06d}-{sec}_{ms}.jpg      RGB 1920x1200
    Rellis-3D/<seq>/pylon_camera_node_label_id/frame{idx:06d}-{sec}_{ms}.png   class ids
    Rellis-3D/<seq>/os1_cloud_node_kitti_bin/{idx:06d}.bin              Ouster OS1-64 scan
    Rellis-3D/<seq>/os1_cloud_node_semantickitti_label_id/{idx:06d}.label  per-point ids
    Rellis-3D/<seq>/poses.txt          optional: row k = row-major 3x4 T_world_lidar of scan k
    Rellis_3D/<seq>/camera_info.txt    "fx fy cx cy" (the separate calibration download)
    Rellis_3D/<seq>/transforms.yaml    os1_cloud_node-pylon_camera_node: q {w,x,y,z}, t {x,y,z}

A frame is an image whose index has a scan (the LiDAR runs at about twice the camera rate).
The transform in ``transforms.yaml`` is camera->LiDAR: ``T_cam_lidar`` is its INVERSE (checked
on the real sample frame: the inverse makes ~77% of labelled points agree with the pixel
labels under them, the matrix as is makes none agree).

RELLIS-3D's Ouster frame has x pointing BACKWARD (y right, z up): the camera looks along its
-x axis (checked on the sample frame: every point that projects has x < 0). trav's LiDAR
frame is x forward, y left, z up, so by default (``rotate_lidar_180=True``) the adapter turns
scans 180 degrees about z (x, y -> -x, -y) and composes the calibration and poses with the
same rotation; projections and per-point labels are unchanged by it.

Base frame: with ``base_height`` (default: the robot's ``footprint.sensor_height``, 1.2 m on
the Warthog) the calibration gets ``T_base_lidar``, the Ouster's pose in a gravity-aligned,
x-forward base frame on the ground (a 180-degree turn about z when the scans keep the files'
x-backward frame, ``rotate_lidar_180=False``; a lift by ``base_height`` either way), so
step/slope, the footprint and inspect's BEV are in that frame whichever way the scans are
stored.
"""

from __future__ import annotations

import re
from collections.abc import Sequence as Seq
from pathlib import Path

import numpy as np
import yaml

from trav.data import Calib, Frame, Sequence, Trajectory
from trav.datasets.base import Dataset
from trav.datasets.calib_io import (
    batch_to_4x4,
    find_file,
    quat_trans_to_matrix,
    read_numeric_rows,
    read_scan_with_labels,
    unique_dirs,
)
from trav.datasets.classes import ClassMap
from trav.io import DataError, check_label_size, read_image, read_mask
from trav.registry import DATASETS

#: The RELLIS-3D ontology (``ontology.yaml`` of the dataset's tool repository).
RELLIS_CLASSES: dict[int, str] = {
    0: "void", 1: "dirt", 3: "grass", 4: "tree", 5: "pole", 6: "water", 7: "sky",
    8: "vehicle", 9: "object", 10: "asphalt", 12: "building", 15: "log", 17: "person",
    18: "fence", 19: "bush", 23: "concrete", 27: "barrier", 31: "puddle", 33: "mud",
    34: "rubble",
}  # fmt: skip

DATA_DIR, CALIB_DIR = "Rellis-3D", "Rellis_3D"
IMAGE_DIR, PIXEL_LABEL_DIR = "pylon_camera_node", "pylon_camera_node_label_id"
SCAN_DIR, POINT_LABEL_DIR = "os1_cloud_node_kitti_bin", "os1_cloud_node_semantickitti_label_id"
EXTRINSIC_KEY = "os1_cloud_node-pylon_camera_node"
#: (4, 4) 180-degree turn about z: Ouster frame (x back, y right) -> trav LiDAR frame (x fwd,
#: y left). Its own inverse.
R_OUSTER_TO_TRAV = np.diag([-1.0, -1.0, 1.0, 1.0])
_IMAGE_NAME = re.compile(r"^frame(\d+)-(\d+)_(\d+)\.jpg$")


def _seq_name(name: str) -> str:
    return name.zfill(5) if name.isdigit() else name


def read_camera_info(path: Path) -> np.ndarray:
    """``camera_info.txt`` (one line ``fx fy cx cy``) -> (3, 3) float64 K."""
    fx, fy, cx, cy = read_numeric_rows(path, 4, "camera_info (fx fy cx cy)").reshape(-1, 4)[0]
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def read_transforms(path: Path) -> np.ndarray:
    """``transforms.yaml`` -> (4, 4) float64 ``T_cam_lidar`` (the INVERSE of the q,t matrix)."""
    try:
        doc = yaml.safe_load(path.read_text())
        node = doc[EXTRINSIC_KEY]
        q = [node["q"][k] for k in "wxyz"]
        t = [node["t"][k] for k in "xyz"]
    except (yaml.YAMLError, KeyError, TypeError) as e:
        raise DataError(
            f"{path}: expected '{EXTRINSIC_KEY}: {{q: {{w,x,y,z}}, t: {{x,y,z}}}}' ({e!r})"
        ) from None
    if abs(np.linalg.norm(q) - 1.0) > 1e-3:
        raise DataError(f"{path}: quaternion {q} is not unit length")
    # The published q,t is the camera pose in the LiDAR frame (camera -> LiDAR).
    return np.linalg.inv(quat_trans_to_matrix(q, t))


@DATASETS.register("rellis")
class RellisDataset(Dataset):
    """RELLIS-3D off-road drives (camera + Ouster OS1-64).

    Args:
        root: the folder containing ``Rellis-3D/`` (``Rellis-3D/`` itself is accepted too).
        calib_root: folder holding the calibration download (``Rellis_3D/<seq>/`` under it,
            or ``<seq>/`` directly); ``None`` looks only in the sequence folder and in
            ``Rellis_3D/`` next to ``Rellis-3D/``.
        split: split -> sequence folder names (5 digits, e.g. ``"00001"``).
        sequences: override every split with these sequences.
        traversable_classes / ignore_classes: ontology names labelled 1 / 255 in ``gt``.
        dense_trajectory: build the trajectory from every scan between the first and last
            imaged one (times interpolated linearly in scan index between the image
            timestamps), not only from the imaged scans, so footprints see every pose.
        rotate_lidar_180: turn the Ouster frame (x backward) into trav's x-forward LiDAR
            frame (see the module docstring); ``False`` keeps the files' frame.
        base_height: the Ouster's height (m) above the ground, giving the calibration a
            ``T_base_lidar`` (module docstring); ``None``: no base frame.
    """

    def __init__(
        self,
        *,
        root: str,
        calib_root: str | None = None,
        split: dict[str, Seq[str]] | None = None,
        sequences: Seq[str] | None = None,
        traversable_classes: Seq[str] = ("dirt", "grass", "asphalt", "concrete", "mud", "rubble"),
        ignore_classes: Seq[str] = ("sky", "void"),
        dense_trajectory: bool = True,
        rotate_lidar_180: bool = True,
        base_height: float | None = None,
    ):
        super().__init__(root=root, split=split, sequences=sequences)
        self.calib_root = None if calib_root in (None, "") else str(calib_root)
        self.class_map = ClassMap(RELLIS_CLASSES, traversable_classes, ignore_classes)
        self.dense_trajectory = bool(dense_trajectory)
        # T_file_lidar: maps trav-LiDAR-frame points into the files' Ouster frame
        self._T_file_lidar = R_OUSTER_TO_TRAV if rotate_lidar_180 else np.eye(4)
        self._T_base_lidar = None
        if base_height is not None:  # base = trav's x-forward frame lifted to the ground
            lift = np.eye(4)
            lift[2, 3] = float(base_height)
            self._T_base_lidar = lift @ R_OUSTER_TO_TRAV @ self._T_file_lidar

    def canonical_name(self, name) -> str:
        """"1" or 1 (YAML ints lose their zeros) -> the 5-digit folder name "00001"."""
        return _seq_name(str(name))

    # -- layout ---------------------------------------------------------------------------
    def data_dir(self) -> Path:
        """The ``Rellis-3D/`` folder (``root/Rellis-3D`` or ``root`` itself)."""
        root = Path(self.root)
        if (root / DATA_DIR).is_dir():
            return root / DATA_DIR
        if root.is_dir() and (root.name == DATA_DIR or any((d / IMAGE_DIR).is_dir() for d in root.iterdir())):
            return root
        raise DataError(
            f"{root}: not a RELLIS-3D root: expected {root / DATA_DIR}/<seq>/{IMAGE_DIR}/ "
            f"(set dataset.root to the folder that contains {DATA_DIR}/)"
        )

    def available_sequences(self) -> list[str]:
        d = self.data_dir()
        return sorted(p.name for p in d.iterdir() if (p / IMAGE_DIR).is_dir() and (p / SCAN_DIR).is_dir())

    def calib_dirs(self, name: str) -> list[Path]:
        """Where calibration (and poses) of sequence ``name`` are looked for, in order."""
        data = self.data_dir()
        cr = Path(self.calib_root) if self.calib_root else None
        return unique_dirs([
            data / name,
            cr / CALIB_DIR / name if cr else None,
            cr / name if cr else None,
            data.parent / CALIB_DIR / name,
        ])  # fmt: skip

    def load_calib(self, name: str, image_size: tuple[int, int]) -> Calib:
        dirs = self.calib_dirs(name)
        k_path = find_file("camera_info.txt", dirs, f"RELLIS-3D {name} intrinsics")
        t_path = find_file("transforms.yaml", dirs, f"RELLIS-3D {name} extrinsics")
        K, T = read_camera_info(k_path), read_transforms(t_path)
        try:
            return Calib(K=K, T_cam_lidar=T @ self._T_file_lidar, image_size=image_size, dist=None,
                         T_base_lidar=self._T_base_lidar)
        except ValueError as e:
            raise DataError(f"{k_path} / {t_path}: {e}") from None

    def _inputs(self, name: str, seq_dir: Path, names: list[str], frame_ids: list[str]):
        """``inputs(i)``: the files frame ``i``'s label is made from (label store fingerprint)."""
        dirs = self.calib_dirs(name)
        shared = [next((d / f for d in dirs if (d / f).is_file()), dirs[0] / f)  # the file read
                  for f in ("camera_info.txt", "transforms.yaml", "poses.txt")]
        return lambda i: [*shared, seq_dir / IMAGE_DIR / names[i], seq_dir / SCAN_DIR / f"{frame_ids[i]}.bin"]

    # -- sequence -------------------------------------------------------------------------
    def load_sequence(self, name: str) -> Sequence:
        seq_dir = self.data_dir() / name
        img_dir = seq_dir / IMAGE_DIR
        if not img_dir.is_dir():
            raise DataError(f"{img_dir}: image folder not found")
        images: dict[int, tuple[str, float]] = {}
        for p in img_dir.iterdir():
            m = _IMAGE_NAME.match(p.name)
            if m:  # the ms field is milliseconds: frame000104-1581624663_149 -> ...663.149 s
                images[int(m[1])] = (p.name, int(m[2]) + int(m[3]) / 1000.0)
        scans = {int(p.stem) for p in (seq_dir / SCAN_DIR).glob("*.bin") if p.stem.isdigit()}
        idx = np.array(sorted(set(images) & scans), dtype=np.int64)
        if len(idx) == 0:
            raise DataError(
                f"{seq_dir}: no image in {IMAGE_DIR}/ (frame<idx>-<sec>_<ms>.jpg, {len(images)} "
                f"found) has a scan {SCAN_DIR}/<idx:06d>.bin ({len(scans)} found)"
            )
        names = [images[i][0] for i in idx]
        times = np.array([images[i][1] for i in idx])
        if np.any(np.diff(times) <= 0):
            k = int(np.argmax(np.diff(times) <= 0))
            raise DataError(f"{img_dir}: image timestamps not increasing at {names[k]} -> {names[k + 1]}")
        first = read_image(img_dir / names[0])
        calib = self.load_calib(name, (first.shape[1], first.shape[0]))
        trajectory = self._trajectory(name, idx, times)
        frame_ids = [f"{i:06d}" for i in idx]
        cmap = self.class_map
        seq: Sequence

        def loader(i: int) -> Frame:
            stem = Path(names[i]).stem
            image = read_image(img_dir / names[i])
            if image.shape[1::-1] != calib.image_size:
                raise DataError(f"{img_dir / names[i]}: size {image.shape[1::-1]} != first image's {calib.image_size}")
            scan_path = seq_dir / SCAN_DIR / f"{frame_ids[i]}.bin"
            points, pcls = read_scan_with_labels(scan_path, seq_dir / POINT_LABEL_DIR / f"{frame_ids[i]}.label")
            # p_lidar = T_lidar_file p_file; the rotation is its own inverse (R^-1 = R^T = R)
            points[:, :3] = points[:, :3] @ self._T_file_lidar[:3, :3].astype(np.float32)
            lab_path = seq_dir / PIXEL_LABEL_DIR / f"{stem}.png"
            pix = check_label_size(read_mask(lab_path), image, lab_path) if lab_path.is_file() else None
            return Frame(
                image=image, points=points, calib=calib,
                pose=seq.poses[i].copy() if seq.pose_valid[i] else None,
                timestamp=float(times[i]), sequence=name, index=i, frame_id=frame_ids[i],
                gt=cmap(pix) if pix is not None else None, pixel_classes=pix, point_classes=pcls,
                no_returns=scan_path.stat().st_size // 16 - len(points),
            )  # fmt: skip

        seq = Sequence(
            name=name, calib=calib, frame_ids=frame_ids, timestamps=times, trajectory=trajectory,
            loader=loader, inputs=self._inputs(name, seq_dir, names, frame_ids),
            meta={"dataset": "rellis", "scene": "off-road", "class_names": dict(RELLIS_CLASSES),
                  "scan_indices": idx.tolist(), "images_without_scan": len(images) - len(idx)},
        )  # fmt: skip
        return seq

    def _trajectory(self, name: str, idx: np.ndarray, times: np.ndarray) -> Trajectory | None:
        """LiDAR trajectory from ``poses.txt`` (None when the drive has none).

        ``idx``: (F,) int scan indices of the frames; ``times``: (F,) their image timestamps.
        Scans without an image get times interpolated linearly in scan index (the LiDAR runs
        at a steady 10 Hz), so the footprint stage sees the full-rate trajectory."""
        try:
            path = find_file("poses.txt", self.calib_dirs(name), f"RELLIS-3D {name} poses")
        except DataError:
            return None
        rows = read_numeric_rows(path, 12, "pose (row-major 3x4)")
        need = int(idx.max()) + 1
        if len(rows) < need:
            raise DataError(
                f"{path}: {len(rows)} pose rows but scan index {need - 1} needs at least {need} "
                "(row k is the pose of scan k)"
            )
        try:  # a non-rigid pose is an error naming the file
            if self.dense_trajectory and len(idx) > 1:
                scan = np.arange(idx[0], idx[-1] + 1)
                return Trajectory(np.interp(scan, idx, times), batch_to_4x4(rows[scan]) @ self._T_file_lidar)
            return Trajectory(times, batch_to_4x4(rows[idx]) @ self._T_file_lidar)
        except ValueError as e:
            raise DataError(f"{path}: {e}") from None
