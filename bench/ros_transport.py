"""Messages lost between the player and a subscriber (not a test: it prints).

    python bench/ros_transport.py [--seconds 20] [--hz 10] [--depth 5] [--busy 0.0] [--runs 1]
                                  [--points N] [--image WxH]

The player (``python -m trav.ros.play --stamps now --loop``, reliable publishers) publishes the
default synthetic world's test drive at ``--hz`` to a subscriber in this process with the node's
input QoS (sensor data: best effort, keep last ``--depth``), one SingleThreadedExecutor as in
the node. ``--points N`` (and ``--image WxH``, default 320x192): instead of the player, a
plain publisher process sends a WxH rgb8 image and an N-point x, y, z, intensity cloud (16 B a
point) with one stamp at ``--hz``, nothing else: the message sizes alone. ``--busy F``: a thread here holds the GIL for F of every 100 ms (numpy-free Python
spinning) as the node's worker does while it predicts. Prints per topic how many distinct
stamps arrived of those the player published (the player's own count, from its log), per run.
Both processes get trav's Fast DDS profile as the node and the player do
(:func:`trav.ros.fastdds.apply_profile`): ``TRAV_ROS_FASTDDS_PROFILE=0`` before the command
for Fast DDS's defaults, ``=path.xml`` (or ``FASTRTPS_DEFAULT_PROFILES_FILE``) for another.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def run_once(args, drive: Path, recorded_hz: float, tmp: Path, k: int) -> dict:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image, PointCloud2

    env = dict(os.environ)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.update(ROS_DOMAIN_ID=str(1 + (os.getpid() + k) % 100),
               PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])),
               OMP_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    os.environ.update({x: env[x] for x in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("trav_transport_bench", context=ctx)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=args.depth, reliability=ReliabilityPolicy.BEST_EFFORT)
    stamps = {"image": set(), "cloud": set(), "odom": set()}

    def cb(key):
        return lambda m: stamps[key].add((m.header.stamp.sec, m.header.stamp.nanosec))

    node.create_subscription(Image, "/camera/image", cb("image"), qos)
    node.create_subscription(PointCloud2, "/lidar/points", cb("cloud"), qos)
    node.create_subscription(Odometry, "/odom", cb("odom"), qos)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    threading.Thread(target=ex.spin, daemon=True).start()
    stop = threading.Event()

    def busy():
        while not stop.is_set():
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < args.busy * 0.1:
                pass
            time.sleep(max(0.0, 0.1 - args.busy * 0.1))

    if args.busy > 0:
        threading.Thread(target=busy, daemon=True).start()
    log = tmp / f"play{k}.log"
    if args.points:
        cmd = [sys.executable, str(Path(__file__).resolve()), "--publish", "--points", str(args.points),
               "--image", args.image, "--hz", str(args.hz)]
    else:
        cmd = [sys.executable, "-m", "trav.ros.play", str(drive), "--rate", f"{args.hz / recorded_hz:g}",
               "--stamps", "now", "--loop", "--wait", "60"]
    player = subprocess.Popen(cmd, env=env, stdout=open(log, "w"), stderr=subprocess.STDOUT)
    time.sleep(args.seconds)
    player.send_signal(signal.SIGINT)
    player.wait(timeout=30)
    time.sleep(0.5)
    stop.set()
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    text = log.read_text()
    m = re.search(r"(\d+) frames published", text)
    return {"published": int(m.group(1)) if m else -1, **{key: len(v) for key, v in stamps.items()},
            "log": text.strip().splitlines()[-1] if text.strip() else ""}


def publish(args) -> None:
    """``--publish``: the plain publisher (reliable, depth 10, as the player's)."""
    import numpy as np
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image, PointCloud2

    from trav.ros import convert as C

    w, h = (int(v) for v in args.image.split("x"))
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    pts = rng.normal(size=(args.points, 4)).astype(np.float32)
    cols = {n: pts[:, k] for k, n in enumerate(("x", "y", "z", "intensity"))}
    from rclpy.signals import SignalHandlerOptions

    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))  # ends after a whole frame: exact counts
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("trav_transport_pub")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pi, pc = node.create_publisher(Image, "/camera/image", qos), node.create_publisher(PointCloud2, "/lidar/points", qos)
    while pi.get_subscription_count() == 0 or pc.get_subscription_count() == 0:
        time.sleep(0.05)
    time.sleep(0.5)
    n, t0 = 0, time.time()
    while not stop:
        hdr = C.header(time.time(), "camera")
        pi.publish(C.rgb_image(rgb, hdr))
        pc.publish(C.cloud(cols, hdr))
        n += 1
        time.sleep(max(0.0, t0 + n / args.hz - time.time()))
    print(f"trav.ros.play: {n} frames published in {time.time() - t0:.1f} s", file=sys.stderr)
    time.sleep(0.5)
    node.destroy_node()
    rclpy.try_shutdown()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--hz", type=float, default=10.0)
    ap.add_argument("--depth", type=int, default=5, help="the subscriptions' keep-last depth (the node's: 5)")
    ap.add_argument("--busy", type=float, default=0.0, help="fraction of each 100 ms a thread here holds the GIL")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--points", type=int, default=0, help="a plain publisher of N-point clouds instead of the player")
    ap.add_argument("--image", default="320x192", help="WxH of its rgb8 images")
    ap.add_argument("--publish", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    from trav.ros.fastdds import apply_profile

    # what the node and the player do (TRAV_ROS_FASTDDS_PROFILE=0: Fast DDS's defaults), once,
    # so that every run's publisher and subscriber have the same environment
    profile = apply_profile()
    if args.publish:
        return publish(args)
    from bench.ros_node import default_world_test_drive
    from trav.datasets.folder import FolderDataset

    drive = default_world_test_drive()
    seq = FolderDataset(root=str(drive.parent)).load_sequence(drive.name)
    recorded_hz = (len(seq) - 1) / (seq.timestamps[-1] - seq.timestamps[0])
    tmp = Path(tempfile.mkdtemp(prefix="trav-bench-transport-"))
    what = f"plain publisher {args.image} image + {args.points}-point cloud" if args.points else \
        f"player, camera {seq.calib.image_size[0]}x{seq.calib.image_size[1]}"
    print(f"{what}, {args.hz:g} Hz, {args.seconds:g} s, depth "
          f"{args.depth}, busy {args.busy:g}, discovery {os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')}, "
          f"{profile}, load {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for k in range(args.runs):
        r = run_once(args, drive, recorded_hz, tmp, k)
        n = r["published"]
        print(f"run {k}: published {n} frames; received images {r['image']} ({n - r['image']} lost), "
              f"clouds {r['cloud']} ({n - r['cloud']} lost), odom {r['odom']}; load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
