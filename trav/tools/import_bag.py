"""Import a ROS 1 ``.bag`` or a ROS 2 bag into one folder-format sequence.

    python -m trav.tools.import_bag drive.bag data/myrobot \\
        --image-topic /camera/color/image_raw --cloud-topic /velodyne_points \\
        --odom-topic /odom --camera-info-topic /camera/color/camera_info

writes ``data/myrobot/<sequence>/`` (``calib.yaml``, ``frames.txt``, ``poses.txt``, ``images/``,
``lidar/``, ``import_report.yaml``); then ``python -m trav.run dataset=folder
dataset.root=data/myrobot stages=[inspect]``. See ``docs/bring-your-own-robot.md``.

Conventions: the **LiDAR frame** is the cloud's ``header.frame_id`` unless
``--extrinsic-frames CAM LIDAR`` names another one (the clouds are then moved into it with
``/tf_static``). ``T_cam_lidar`` maps LiDAR points into the camera's *optical* frame (ROS
``*_optical_frame``: x right, y down, z forward, the OpenCV axes trav uses). Poses are
``T_world_lidar = T_world_base @ T_base_lidar`` (odometry or ``/tf`` times ``/tf_static``),
written as a TUM trajectory at the pose source's own rate. A frame is a LiDAR scan paired
with the image nearest in time; its timestamp is the scan's (``--frame-stamp image`` for the
image's).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import logging
import shutil
import sqlite3
import struct
import sys
from collections.abc import Sequence as Seq
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from trav.data import Calib, Trajectory
from trav.datasets.folder import write_calib_yaml
from trav.errors import TravError, one_line
from trav.io import atomic_write_bytes, atomic_write_text, write_png, write_scan
from trav.tools.bag_calib import load_extrinsic_yaml, load_intrinsics_yaml, load_transform_yaml
from trav.tools.bag_messages import BagImportError, pointcloud2_to_points
from trav.tools.bag_reader import decode_image, open_bag, scan_bag
from trav.tools.bag_sync import check_overlap, lidar_trajectory, no_pairs_error, pair_nearest

log = logging.getLogger("trav.import_bag")


@dataclass
class ImportReport:
    """What an import wrote and what it left out (also saved as ``import_report.yaml``)."""

    sequence_dir: str
    frames: int
    image_messages: int
    cloud_messages: int
    frames_without_pose: int
    pose_source: str
    pose_rate_hz: float
    max_pair_dt_s: float
    lidar_frame: str
    camera_frame: str
    dropped: dict[str, int] = field(default_factory=dict)

    def summary(self) -> str:
        lines = [f"wrote {self.frames} frames to {self.sequence_dir}",
                 f"  from {self.cloud_messages} clouds and {self.image_messages} images "
                 f"(largest image-cloud offset {self.max_pair_dt_s * 1e3:.1f} ms)",
                 f"  poses: {self.pose_source} at {self.pose_rate_hz:.1f} Hz; "
                 f"{self.frames_without_pose} frames outside its time span have no pose"]
        lines += [f"  dropped {n}: {why}" for why, n in self.dropped.items() if n]
        return "\n".join(lines)


def import_bag(bags: Seq[str | Path], out: str | Path, *, image_topic: str, cloud_topic: str,
               odom_topic: str | None = None, tf_frames: tuple[str, str] | None = None,
               camera_info_topic: str | None = None, intrinsics: str | Path | None = None,
               extrinsic_frames: tuple[str, str] | None = None, extrinsic: str | Path | None = None,
               tolerance: float = 0.05, sequence: str | None = None, frame_stamp: str = "lidar",
               intensity_scale: float = 1.0, rectified: bool = False, base_frame: str | None = None,
               base_lidar: str | Path | None = None, lidar_height: float | None = None,
               overwrite: bool = False, progress: bool = True) -> ImportReport:
    """Convert a bag into ``<out>/<sequence>/`` in the folder format (module docstring).

    Args:
        bags: one ROS 2 bag folder, or one or more ROS 1 ``.bag`` files of one drive.
        out: the dataset root (``dataset.root``); the sequence folder is created in it.
        image_topic: ``sensor_msgs/Image`` (rgb8/bgr8/rgba8/bgra8/mono8) or ``CompressedImage``
            (jpeg/png, stored as the original file).
        cloud_topic: ``sensor_msgs/PointCloud2`` with x, y, z (and optionally intensity).
        odom_topic / tf_frames: the pose source, ``nav_msgs/Odometry`` or ``(world, base)``
            frames looked up in ``/tf``; neither gives a drive without poses.
        camera_info_topic / intrinsics: ``sensor_msgs/CameraInfo`` or a YAML (bag_calib.py).
        extrinsic_frames / extrinsic: ``(camera_optical_frame, lidar_frame)`` looked up in
            ``/tf_static`` or a YAML with ``T_cam_lidar``; default: the frames of the image and
            cloud messages, looked up in ``/tf_static``.
        tolerance: largest image-cloud stamp difference of a pair (seconds).
        frame_stamp: ``"lidar"`` or ``"image"``: whose stamp a frame (and its pose) gets.
        intensity_scale: multiplies the cloud's intensity (e.g. 1/255 for [0, 1]).
        rectified: intrinsics from CameraInfo's P, no distortion (``image_rect`` topics).
        base_frame: the robot's gravity-aligned base frame (x forward, z up, origin on the
            ground under the robot, e.g. ROS ``base_footprint``). When given, ``T_base_lidar``
            (from ``/tf_static``, or ``base_lidar``) is written to ``calib.yaml`` so that
            step/slope, the footprint and the BEV run in it (a tilted or turned LiDAR); it
            also overrides the odometry's ``child_frame_id``.
        base_lidar: YAML with ``T_base_lidar``, for bags without ``/tf_static`` from the base
            frame to the LiDAR frame (default: looked up in ``/tf_static``).
        lidar_height: metres above ground, written to ``calib.yaml`` (the footprint's h).
    """
    if odom_topic is not None and tf_frames is not None:
        raise BagImportError("give one pose source: odom_topic or tf_frames, not both")
    if (camera_info_topic is None) == (intrinsics is None):
        raise BagImportError("give exactly one of camera_info_topic / intrinsics")
    if frame_stamp not in ("lidar", "image"):
        raise BagImportError(f"frame_stamp must be 'lidar' or 'image', got {frame_stamp!r}")
    bags = [Path(b) for b in bags]
    seq_dir = Path(out) / (sequence or bags[0].stem)
    if seq_dir.exists() and any(seq_dir.iterdir()):
        if not overwrite:
            raise BagImportError(f"{seq_dir} exists and is not empty; pass --overwrite to replace it")
        shutil.rmtree(seq_dir)
    reader = open_bag(bags)
    with reading(reader, bags):
        scan = scan_bag(reader, image_topic=image_topic, cloud_topic=cloud_topic, odom_topic=odom_topic,
                        camera_info_topic=camera_info_topic, read_tf=tf_frames is not None,
                        rectified=rectified, intensity_scale=intensity_scale, progress=progress)
        cam_frame, lidar_frame = extrinsic_frames or (scan.image.frame_id, scan.cloud.frame_id)
        T_lidar_cloud = scan.tf.static_transform(lidar_frame, scan.cloud.frame_id, "cloud -> LiDAR frame")
        calib = _calib(scan, intrinsics, extrinsic, cam_frame, lidar_frame, lidar_height)
        if base_frame is not None:  # geometry in the robot's base frame (calib.yaml T_base_lidar)
            calib = dataclasses.replace(calib, T_base_lidar=_base_lidar(scan, base_frame, lidar_frame, base_lidar))
        t_img, t_cld = np.asarray(scan.image.times), np.asarray(scan.cloud.times)
        ci, ii, dropped = pair_nearest(t_cld, t_img, tolerance)
        if len(ci) == 0:
            raise no_pairs_error("cloud", t_cld, "image", t_img, tolerance)
        dropped = {f"clouds with {k}": v for k, v in dropped.items()}
        dropped["images not paired with a cloud"] = len(t_img) - len(ci)
        frame_t = t_cld[ci] if frame_stamp == "lidar" else t_img[ii]
        order = np.argsort(frame_t, kind="stable")
        ci, ii, frame_t = ci[order], ii[order], frame_t[order]
        traj, source = _trajectory(scan, odom_topic, tf_frames, base_frame, lidar_frame, base_lidar)
        valid = check_overlap(frame_t, traj, source) if traj is not None else np.zeros(len(frame_t), bool)
        empty = _write_frames(reader, scan, seq_dir, ci, ii, calib, T_lidar_cloud, intensity_scale, progress)
    keep = ~np.isin(np.arange(len(ci)), empty)
    for k in empty:  # a frame without a LiDAR point cannot be labelled: drop the whole frame
        for p in (seq_dir / "images").glob(f"{k:06d}.*"):
            p.unlink()
        (seq_dir / "lidar" / f"{k:06d}.bin").unlink(missing_ok=True)
    dropped["frames whose cloud had no valid point"] = len(empty)
    ids = [f"{k:06d}" for k in np.nonzero(keep)[0]]
    header = f"# imported from {', '.join(b.name for b in bags)} by trav.tools.import_bag; stamp = {frame_stamp}\n"
    atomic_write_text(seq_dir / "frames.txt", header + "".join(
        f"{fid} {t:.9f}\n" for fid, t in zip(ids, frame_t[keep], strict=True)))
    write_calib_yaml(seq_dir / "calib.yaml", calib)
    if traj is not None:
        rows = traj.to_tum()
        atomic_write_text(seq_dir / "poses.txt", f"# T_world_lidar from {source}: t tx ty tz qx qy qz qw\n"
                          + "".join(" ".join(f"{v:.9f}" for v in r) + "\n" for r in rows))
    span = traj.times[-1] - traj.times[0] if traj is not None and len(traj) > 1 else 0.0
    report = ImportReport(
        sequence_dir=str(seq_dir), frames=len(ids), image_messages=len(t_img), cloud_messages=len(t_cld),
        frames_without_pose=int((~valid[keep]).sum()), pose_source=source,
        pose_rate_hz=float((len(traj) - 1) / span) if span > 0 else 0.0,
        max_pair_dt_s=float(np.max(np.abs(t_cld[ci] - t_img[ii]))), lidar_frame=lidar_frame,
        camera_frame=cam_frame, dropped={k: int(v) for k, v in dropped.items()})
    if scan.duplicates:
        report.dropped["pose messages with a repeated stamp"] = scan.duplicates
    atomic_write_text(seq_dir / "import_report.yaml", yaml.safe_dump(asdict(report), sort_keys=False))
    return report


@contextlib.contextmanager
def reading(reader, bags):
    """``with reader:`` where rosbags' own errors while opening or reading (a truncated ROS 1
    bag, a malformed ROS 2 database) become one :class:`BagImportError` naming the bag."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Ros1Error
    from rosbags.rosbag2 import ReaderError as Ros2Error

    names = ", ".join(str(b) for b in bags)
    try:
        with reader:
            yield reader
    except (AnyReaderError, Ros1Error, Ros2Error, EOFError, sqlite3.DatabaseError, struct.error) as e:
        raise BagImportError(f"{names}: cannot read the bag ({type(e).__name__}: {str(e)[:160]}); it is "
                             "truncated or corrupt: re-copy it, or repair it (ROS 1: rosbag reindex; "
                             "ROS 2: ros2 bag reindex)") from None


def _calib(scan, intrinsics, extrinsic, cam_frame: str, lidar_frame: str, lidar_height) -> Calib:
    K, dist, size, model = scan.camera_info if intrinsics is None else load_intrinsics_yaml(intrinsics)
    if tuple(size) != tuple(scan.image_size):
        raise BagImportError(
            f"the intrinsics are for {size[0]}x{size[1]} images but {scan.image.topic} has "
            f"{scan.image_size[0]}x{scan.image_size[1]}; use the camera_info/intrinsics of this image topic"
        )
    if extrinsic is not None:
        T = load_extrinsic_yaml(extrinsic)
    else:
        try:
            T = scan.tf.static_transform(cam_frame, lidar_frame, "camera-LiDAR extrinsic (/tf_static)")
        except BagImportError as e:  # a bag without /tf_static: say how to give the extrinsic
            raise BagImportError(f"{e}; pass --extrinsic YAML (T_cam_lidar, LiDAR -> camera optical) or "
                                 "--extrinsic-frames CAM LIDAR of frames the bag has") from None
        if "optical" not in cam_frame:
            log.warning("camera frame %r is not a ROS *_optical_frame; T_cam_lidar must map into the "
                        "optical frame (x right, y down, z forward): pass --extrinsic-frames", cam_frame)
    return Calib(K, T, size, dist, lidar_height, distortion_model=model)


def _trajectory(scan, odom_topic, tf_frames, base_frame, lidar_frame, base_lidar) -> tuple[Trajectory | None, str]:
    """``T_world_lidar`` at the pose source's rate and a description of the source."""
    if odom_topic is not None:
        world, base = scan.odom_frames
        base = base_frame or base
        T_wb, source = scan.odom, f"{odom_topic} ({world} -> {base})"
    elif tf_frames is not None:
        world, base = tf_frames
        T_wb, source = scan.tf.trajectory(world, base, "--tf-frames"), f"/tf ({world} -> {base})"
    else:
        log.warning("no pose source given: the drive gets no poses (inspect works, labeling does not)")
        return None, "none"
    return lidar_trajectory(T_wb, _base_lidar(scan, base, lidar_frame, base_lidar)), source


def _base_lidar(scan, base: str, lidar_frame: str, base_lidar) -> np.ndarray:
    """(4, 4) ``T_base_lidar`` from the ``--base-lidar`` YAML or ``/tf_static``."""
    if base_lidar is not None:
        return load_transform_yaml(base_lidar, "T_base_lidar", "T_lidar_base")
    return scan.tf.static_transform(base, lidar_frame, f"base {base!r} -> LiDAR {lidar_frame!r} (/tf_static; "
                                    "or give --base-lidar YAML)")


def _write_frames(reader, scan, seq_dir: Path, ci, ii, calib: Calib, T_lidar_cloud: np.ndarray,
                  intensity_scale: float, progress: bool) -> list[int]:
    """Second pass: write the paired images and clouds as frame ``k`` (position in ``ci``).
    Returns the frames whose cloud had no valid point. Messages are matched to the first
    pass by their ordinal on their topic (the reader yields them in the same order)."""
    by_img = {int(i): k for k, i in enumerate(ii)}
    by_cld = {int(c): k for k, c in enumerate(ci)}
    counts = {scan.image.topic: 0, scan.cloud.topic: 0}
    conns = [c for c in reader.connections if c.topic in counts]
    moved = not np.allclose(T_lidar_cloud, np.eye(4))
    empty = []
    total = sum(c.msgcount for c in conns)
    for con, _, raw in tqdm(reader.messages(connections=conns), total=total, disable=not progress,
                            desc="write frames", unit="msg"):
        n = counts[con.topic]
        counts[con.topic] += 1
        k = (by_img if con.topic == scan.image.topic else by_cld).get(n)
        if k is None:
            continue
        msg = reader.deserialize(raw, con.msgtype)
        if con.topic == scan.image.topic:
            rgb, ext, data = decode_image(msg, con.msgtype, con.topic)
            if rgb.shape[1::-1] != calib.image_size:
                raise BagImportError(f"{con.topic}: image {n} is {rgb.shape[1]}x{rgb.shape[0]}, "
                                     f"the first was {calib.image_size[0]}x{calib.image_size[1]}")
            path = seq_dir / "images" / f"{k:06d}{ext}"
            if data is not None:  # a jpeg/png from CompressedImage is stored as recorded
                atomic_write_bytes(path, data)
            else:
                write_png(path, rgb, rgb=True)
        else:
            pts = pointcloud2_to_points(msg, con.topic, intensity_scale=intensity_scale)
            if moved:
                pts[:, :3] = (pts[:, :3].astype(np.float64) @ T_lidar_cloud[:3, :3].T + T_lidar_cloud[:3, 3])
            if len(pts) == 0:
                empty.append(k)
            write_scan(seq_dir / "lidar" / f"{k:06d}.bin", pts)
    return empty


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m trav.tools.import_bag",
        description="Import a ROS 1 .bag or ROS 2 bag into trav's folder format "
                    "(docs/bring-your-own-robot.md).")
    p.add_argument("bags", nargs="+", metavar="BAG", help="ROS 2 bag folder, or ROS 1 .bag file(s) of one drive")
    p.add_argument("out", metavar="OUT", help="dataset root (dataset.root); the sequence folder goes in it")
    p.add_argument("--image-topic", required=True, help="sensor_msgs/Image or CompressedImage topic")
    p.add_argument("--cloud-topic", required=True, help="sensor_msgs/PointCloud2 topic")
    pose = p.add_mutually_exclusive_group()
    pose.add_argument("--odom-topic", help="nav_msgs/Odometry topic (the pose source)")
    pose.add_argument("--tf-frames", nargs=2, metavar=("WORLD", "BASE"), help="pose source: /tf from WORLD to BASE")
    intr = p.add_mutually_exclusive_group(required=True)
    intr.add_argument("--camera-info-topic", help="sensor_msgs/CameraInfo topic of the image topic")
    intr.add_argument("--intrinsics", metavar="YAML", help="intrinsics YAML (trav calib.yaml or ROS ost.yaml)")
    ext = p.add_mutually_exclusive_group()
    ext.add_argument("--extrinsic-frames", nargs=2, metavar=("CAM", "LIDAR"),
                     help="camera optical frame and LiDAR frame in /tf_static (default: the messages' frame_ids)")
    ext.add_argument("--extrinsic", metavar="YAML", help="YAML with T_cam_lidar (4x4, LiDAR -> camera optical)")
    p.add_argument("--tolerance", type=float, default=0.05, help="max image-cloud stamp offset of a pair, s (0.05)")
    p.add_argument("--sequence", help="sequence folder name (default: the bag's name)")
    p.add_argument("--frame-stamp", choices=("lidar", "image"), default="lidar", help="whose stamp a frame gets")
    p.add_argument("--intensity-scale", type=float, default=1.0, help="multiplies intensity (1/255 -> [0, 1])")
    p.add_argument("--rectified", action="store_true", help="image topic is rectified: K from CameraInfo.P, no distortion")
    p.add_argument("--base-frame", help="robot base frame (gravity-aligned, x forward, on the ground, e.g. "
                   "base_footprint): T_base_lidar from /tf_static goes into calib.yaml; also overrides "
                   "the odometry's child_frame_id")
    p.add_argument("--base-lidar", metavar="YAML", help="YAML with T_base_lidar when /tf_static lacks it")
    p.add_argument("--lidar-height", type=float, help="LiDAR height above ground (m), written to calib.yaml")
    p.add_argument("--overwrite", action="store_true", help="replace an existing sequence folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: Seq[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        report = import_bag(
            args.bags, args.out, image_topic=args.image_topic, cloud_topic=args.cloud_topic,
            odom_topic=args.odom_topic, tf_frames=tuple(args.tf_frames) if args.tf_frames else None,
            camera_info_topic=args.camera_info_topic, intrinsics=args.intrinsics,
            extrinsic_frames=tuple(args.extrinsic_frames) if args.extrinsic_frames else None,
            extrinsic=args.extrinsic, tolerance=args.tolerance, sequence=args.sequence,
            frame_stamp=args.frame_stamp, intensity_scale=args.intensity_scale, rectified=args.rectified,
            base_frame=args.base_frame, base_lidar=args.base_lidar, lidar_height=args.lidar_height, overwrite=args.overwrite,
            progress=not args.no_progress)
    except TravError as e:  # the bag's or an output's problem: one line, as trav.run prints it
        print(f"trav: error: {one_line(str(e))}", file=sys.stderr)
        return 1
    print(report.summary())
    print(f"check it: python -m trav.run dataset=folder dataset.root={args.out} stages=[inspect]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
