"""Publish a recorded drive on the node's input topics at its recorded rate (no robot needed).

    python -m trav.ros.play DRIVE [--rate 1.0] [--loop] [--wait 30] [--stamps recorded|now]

``DRIVE``: a folder-format dataset (its root, ``--sequence`` picks one, default the first) or
one sequence folder (with ``frames.txt``); or a ROS 1 ``.bag`` / ROS 2 bag folder, read with
trav's bag reader (:mod:`trav.tools.bag_reader`), given its topics with ``--bag-image-topic``,
``--bag-cloud-topic``, ``--bag-odom-topic``.

Each frame goes out as a ``sensor_msgs/Image`` rgb8 (``--compressed``: a PNG
``CompressedImage``) and a ``PointCloud2`` (x, y, z, intensity) with the same stamp; the
drive's poses go out as ``nav_msgs/Odometry`` ``odom_frame -> base_frame`` at their own rate,
``odom_margin`` seconds before the first and after the last frame (T_world_lidar times the
inverse of calib ``T_base_lidar``; without one the odometry is the LiDAR's pose, which is how
the node reads it then). Topics and frame ids default to ``conf/config.yaml`` ``ros``.

Stamps: ``recorded`` (default, as ``ros2 bag play``) keeps the drive's times; ``now`` maps them
onto the wall clock (``now + (t - t_first) / rate``), for latency measurements. ``--loop``
replays with stamps moved on by the drive's length, so they keep increasing.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from trav.errors import DataError, TravError, one_line


def _conf() -> dict:
    from trav.ros.params import _conf as conf

    return conf()["ros"]


def folder_events(drive: Path, sequence: str | None, margin: float):
    """``(events, duration)`` of a folder-format drive: time-sorted ``(t, kind, load)`` with
    ``kind`` ``"odom"`` (load() -> T_world_child 4x4) or ``"frame"`` (load() -> Frame)."""
    from trav.datasets.folder import FolderDataset

    one = (drive / "frames.txt").is_file()
    ds = FolderDataset(root=str(drive.parent if one else drive))
    avail = ds.available_sequences()
    if not avail:
        raise DataError(f"{drive}: no sequence folder with frames.txt in it (trav's folder format)")
    name = drive.name if one else sequence or avail[0]
    if name not in avail:
        raise DataError(f"{drive}: no sequence {name!r}; it has {', '.join(avail)}")
    seq = ds.load_sequence(name)
    if seq.trajectory is None:
        raise DataError(f"{drive / name}: no poses.txt; the node needs odometry")
    T_bl = seq.calib.T_base_lidar
    to_child = np.eye(4) if T_bl is None else np.linalg.inv(T_bl)
    t0, t1 = seq.timestamps[0] - margin, seq.timestamps[-1] + margin
    tr = seq.trajectory
    ev = [(float(t), 0, "odom", (lambda T=T: T @ to_child)) for t, T in zip(tr.times, tr.poses, strict=True)
          if t0 <= t <= t1]
    ev += [(float(t), 1, "frame", (lambda i=i: seq[i])) for i, t in enumerate(seq.timestamps)]
    ev.sort(key=lambda e: (e[0], e[1]))
    return [(t, k, f) for t, _, k, f in ev]


def bag_events(paths: list[Path], image: str, cloud: str, odom: str):
    """Time-sorted ``(t, kind, load)`` of a bag's image, cloud and odometry messages (header
    stamps); ``kind`` ``"image"`` (load() -> RGB), ``"cloud"`` (-> (N, 4) points), ``"odom"``."""
    from trav.ros.convert import odometry_pose
    from trav.tools.bag_messages import message_time, pointcloud2_to_points
    from trav.tools.bag_reader import decode_image, open_bag, topic_types

    reader = open_bag(paths)
    reader.open()
    try:
        types = topic_types(reader)
        missing = [t for t in (image, cloud, odom) if t not in types]
        if missing:
            raise DataError(f"{paths[0]}: topics {missing} are not in the bag (it has {sorted(types)}); "
                            "pass --bag-image-topic, --bag-cloud-topic, --bag-odom-topic")
        conns = [c for c in reader.connections if c.topic in (image, cloud, odom)]
        ev = []  # the deserialised messages are kept (a bag to try the node on is small)
        for con, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, con.msgtype)
            t = message_time(msg, t_ns)
            if con.topic == image:
                ev.append((t, "image", (lambda m=msg, ty=con.msgtype: decode_image(m, ty, image)[0])))
            elif con.topic == cloud:
                ev.append((t, "cloud", (lambda m=msg: pointcloud2_to_points(m, cloud))))
            else:
                ev.append((t, "odom", (lambda m=msg: odometry_pose(m))))
    finally:
        reader.close()
    ev.sort(key=lambda e: e[0])
    return ev


class Player:
    """Publishers for the three inputs; :meth:`publish` sends one event at a given stamp."""

    def __init__(self, node, args, conf: dict):
        from nav_msgs.msg import Odometry
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import CompressedImage, Image, PointCloud2

        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)  # matches best-effort subscribers too
        self.args, self.conf, self.node = args, conf, node
        self.image = node.create_publisher(CompressedImage if args.compressed else Image, args.image_topic, qos)
        self.cloud = node.create_publisher(PointCloud2, args.cloud_topic, qos)
        self.odom = node.create_publisher(Odometry, args.odom_topic, qos)
        self.frames = 0

    def wait_for_subscribers(self, timeout: float) -> bool:
        import rclpy

        deadline = time.monotonic() + timeout
        pubs = (self.image, self.cloud, self.odom)
        while time.monotonic() < deadline and rclpy.ok():
            if all(p.get_subscription_count() > 0 for p in pubs):
                time.sleep(0.5)  # let the subscribers' side of the match settle too
                return True
            time.sleep(0.05)
        return False

    def send_image(self, rgb: np.ndarray, stamp: float) -> None:
        from trav.ros import convert as C

        hdr = C.header(stamp, self.conf["player"]["camera_frame"])
        self.image.publish(C.compressed_image(rgb, hdr) if self.args.compressed else C.rgb_image(rgb, hdr))

    def send_cloud(self, pts: np.ndarray, stamp: float) -> None:
        from trav.ros import convert as C

        cols = {n: pts[:, k] for k, n in enumerate(("x", "y", "z", "intensity"))}
        self.cloud.publish(C.cloud(cols, C.header(stamp, self.conf["player"]["lidar_frame"])))

    def send_odom(self, T: np.ndarray, stamp: float) -> None:
        from trav.ros import convert as C

        self.odom.publish(C.odometry(T, C.header(stamp, self.conf["odom_frame"]), self.conf["base_frame"]))

    def publish(self, kind: str, load, stamp: float) -> None:
        if kind == "odom":
            self.send_odom(load(), stamp)
        elif kind == "frame":
            f = load()
            self.send_image(f.image, stamp)
            self.send_cloud(f.points, stamp)
            self.frames += 1
        elif kind == "image":
            self.send_image(load(), stamp)
            self.frames += 1
        else:
            self.send_cloud(load(), stamp)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    conf = _conf()
    p = argparse.ArgumentParser(prog="python -m trav.ros.play", description=__doc__.split("\n\n")[0])
    p.add_argument("drive", type=Path, metavar="DRIVE", help="folder-format dataset or sequence, or a ROS 1/2 bag")
    p.add_argument("--sequence", help="which sequence of a dataset root (default: the first)")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (1.0: the recorded rate)")
    p.add_argument("--loop", action="store_true", help="replay until interrupted")
    p.add_argument("--wait", type=float, default=0.0, metavar="S",
                   help="wait up to S seconds for a subscriber on every topic before playing (0: do not wait)")
    p.add_argument("--stamps", choices=("recorded", "now"), default="recorded", help="header stamps (see above)")
    p.add_argument("--compressed", action="store_true", help="images as PNG CompressedImage (node: image_type:=compressed)")
    p.add_argument("--image-topic", default=conf["image_topic"])
    p.add_argument("--cloud-topic", default=conf["cloud_topic"])
    p.add_argument("--odom-topic", default=conf["odom_topic"])
    for k in ("image", "cloud", "odom"):
        p.add_argument(f"--bag-{k}-topic", help=f"the bag's {k} topic (bags only)")
    args, ros_args = p.parse_known_args(argv)
    if args.rate <= 0:
        p.error("--rate must be > 0")
    args.ros_args = ros_args
    return args


def load_events(args, conf: dict):
    d = args.drive
    if not d.exists():
        raise DataError(f"{d}: drive not found (a folder-format dataset or sequence, or a bag)")
    if d.suffix == ".bag" or (d / "metadata.yaml").is_file():
        if not (args.bag_image_topic and args.bag_cloud_topic and args.bag_odom_topic):
            raise DataError(f"{d}: a bag needs --bag-image-topic, --bag-cloud-topic and --bag-odom-topic")
        return bag_events([d], args.bag_image_topic, args.bag_cloud_topic, args.bag_odom_topic)
    return folder_events(d, args.sequence, float(conf["player"]["odom_margin"]))


def main(argv: list[str] | None = None) -> int:
    try:
        import rclpy
        from rclpy.executors import ExternalShutdownException
    except ImportError:
        print("trav: error: trav.ros needs rclpy: pip install -e '.[ros]' (or source a ROS 2 install)", file=sys.stderr)
        return 1

    args = parse_args(sys.argv[1:] if argv is None else argv)
    conf = _conf()
    from trav.tools.bag_messages import BagImportError

    try:
        events = load_events(args, conf)
    except (TravError, BagImportError, ValueError) as e:
        print(f"trav: error: {one_line(str(e))}", file=sys.stderr)
        return 1
    if not events:
        print(f"trav: error: {args.drive}: nothing to play", file=sys.stderr)
        return 1
    from trav.ros.fastdds import apply_profile

    try:
        apply_profile()  # its publishers' shared-memory segment holds a frame (trav/ros/fastdds.py)
    except TravError as e:
        print(f"trav: error: {one_line(str(e))}", file=sys.stderr)
        return 1
    rclpy.init(args=["play", *args.ros_args])
    node = rclpy.create_node("trav_play")
    player = Player(node, args, conf)
    try:
        if args.wait > 0 and not player.wait_for_subscribers(args.wait):
            print(f"trav: error: no subscriber on {args.image_topic}, {args.cloud_topic} and {args.odom_topic} "
                  f"within --wait {args.wait:g} s; is the node running (same ROS_DOMAIN_ID)?", file=sys.stderr)
            return 1
        t_first, t_last = events[0][0], events[-1][0]
        length = t_last - t_first + (t_last - t_first) / max(1, len(events) - 1)
        loop, wall0 = 0, time.time()
        while rclpy.ok():
            for t, kind, load in events:
                rel = (t - t_first + loop * length) / args.rate
                stamp = wall0 + rel if args.stamps == "now" else t + loop * length
                payload = _preload(kind, load)
                delay = wall0 + rel - time.time()
                if delay > 0:
                    time.sleep(delay)
                player.publish(kind, payload, stamp)
            loop += 1
            if not args.loop:
                break
        time.sleep(0.5)  # let reliable subscribers receive the last messages
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise  # a bug; after SIGINT a publish on the closed context fails, which is the end
    finally:
        if player.frames:  # also after SIGINT (--loop): what a subscriber's count is compared with
            print(f"trav.ros.play: {player.frames} frames published in {time.time() - wall0:.1f} s", file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _preload(kind: str, load):
    """Read the frame from disk before its time comes, so the publish itself is on time."""
    value = load()
    return lambda: value


if __name__ == "__main__":
    sys.exit(main())
