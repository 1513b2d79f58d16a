"""The live node's end-to-end latency over the real ROS 2 middleware (not a test: it prints).

    python bench/ros_node.py [--checkpoint CKPT] [--seconds 20] [--hz 10] [--threads 1] [WORLD OVERRIDES]

The player (``python -m trav.ros.play``, ``--stamps now --loop``) publishes the default
synthetic world's test drive (320 x 192 camera, 32 x 1024 LiDAR; generated on first use) at
``--hz`` into the node (``python -m trav.ros.node``, ``threads:=1``, CPU), three processes on
one machine, Fast DDS on localhost, a ROS domain id of this run's own. Without
``--checkpoint`` the network is ``conf/model/dual_stream.yaml`` with random weights at the
training size ``train.image_size`` (the speed does not depend on the weights).

Prints: end-to-end latency (the camera stamp, i.e. when the player published the image, to
the traversability image arriving here) p50 / p90 / p99 in ms, the node's own step time
(decode + predict + publish), frames received and dropped, and the node's CPU use (its user +
system time over the wall time: 100% = one core) and its CPU time per frame processed (less
sensitive to the machine's load than the latencies, though not immune: 83 ms quiet, 101 ms
at load 4.3 here; the node fits one core at 10 Hz while it stays under 100 ms). Goals
(issue 20): p90 <= 100 ms, nothing dropped at 10 Hz. ``ROS_AUTOMATIC_DISCOVERY_RANGE`` set
in the environment is kept (default LOCALHOST).

Also printed: a frame's size (image + cloud, the largest of the drive) and the Fast DDS profile
the node and the player load (trav's 16 MiB shared-memory segment unless
``TRAV_ROS_FASTDDS_PROFILE=0`` or the user's own; docs/ros2.md "Lost messages"), the node's
count of images and scans its subscriptions received and the player's of frames it published
over the same run: fewer received than published is the middleware's loss, not the node's.
``WORLD OVERRIDES`` (Hydra, e.g. ``dataset.robot_body=null``: no blind zone, 565 KB frames)
play another synthetic world.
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

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def default_world_test_drive(overrides: list[str] | None = None) -> Path:
    """The default synthetic world's (generated on first use) test sequence folder; Hydra
    ``overrides`` (``dataset.robot_body=null``) pick another world."""
    from hydra import compose, initialize_config_dir

    from trav.stages.context import build_dataset

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=list(overrides or []))
    ds = build_dataset(cfg.dataset)
    name = ds.sequence_names("test")[0]
    return next(p for p in Path(ds.root).rglob(name) if p.is_dir() and (p / "frames.txt").is_file())


def random_checkpoint(out: Path) -> Path:
    """``conf/model/dual_stream.yaml`` (random image weights) as a trav checkpoint at 320 x 192."""
    import lightning.pytorch as pl
    import torch
    import yaml

    from trav.models.module import TravLightningModule

    model = yaml.safe_load((REPO / "conf" / "model" / "dual_stream.yaml").read_text())
    model["image_encoder"]["weights"] = None
    size = tuple(yaml.safe_load((REPO / "conf" / "config.yaml").read_text())["train"]["image_size"])
    module = TravLightningModule(model, {"name": "refined"}, image_size=size)
    path = out / "random.ckpt"
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams),
                "pytorch-lightning_version": pl.__version__}, str(path))
    return path


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a process so far (``/proc/<pid>/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, help="a trav checkpoint (default: random weights)")
    ap.add_argument("--seconds", type=float, default=20.0, help="how long to play (the drive loops)")
    ap.add_argument("--hz", type=float, default=10.0, help="frames per second published")
    ap.add_argument("--threads", default="1", help="the node's torch threads")
    ap.add_argument("--map-rate", type=float, default=2.0,
                    help="the node's map_rate (Hz of ~/map; conf/config.yaml ros.map_rate: 2), read by a subscriber here")
    ap.add_argument("world", nargs="*", help="Hydra overrides of the world played (default: the default world)")
    args = ap.parse_args()

    env = dict(os.environ)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # SUBNET: Fast DDS may use shared memory
    env.update(ROS_DOMAIN_ID=str(1 + os.getpid() % 100),
               PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])),
               OMP_NUM_THREADS=str(args.threads))
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    drive = default_world_test_drive(args.world)
    from trav.datasets.folder import FolderDataset

    seq = FolderDataset(root=str(drive.parent)).load_sequence(drive.name)
    from trav.ros.fastdds import apply_profile

    profile = apply_profile(dict(env))  # what the node and the player will do (each applies it itself)
    W, H = seq.calib.image_size
    frame_kb = (W * H * 3 + 16 * max(seq[i].points.shape[0] for i in range(len(seq)))) / 1e3
    recorded_hz = (len(seq) - 1) / (seq.timestamps[-1] - seq.timestamps[0])
    tmp = Path(tempfile.mkdtemp(prefix="trav-bench-ros-"))
    ckpt = args.checkpoint or random_checkpoint(tmp)

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import OccupancyGrid
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image

    from trav.ros.diagnostics import diagnostics_values

    rclpy.init()
    rx = rclpy.create_node("trav_bench")
    lat, lock = [], threading.Lock()

    def on_trav(msg) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        with lock:
            lat.append(time.time() - t)

    rx.create_subscription(Image, "/trav/traversability", on_trav, QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    maps = []  # a planner reads the map: without a subscriber the node builds none
    rx.create_subscription(OccupancyGrid, "/trav/map", lambda m: maps.append(time.monotonic()),
                           QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                      durability=DurabilityPolicy.TRANSIENT_LOCAL))
    diag = []
    rx.create_subscription(DiagnosticArray, "/trav/diagnostics", lambda m: diag.append(diagnostics_values(m)),
                           QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE))
    ex = SingleThreadedExecutor()
    ex.add_node(rx)
    threading.Thread(target=ex.spin, daemon=True).start()

    node = subprocess.Popen([sys.executable, "-m", "trav.ros.node", "--ros-args", "-p", f"checkpoint:={ckpt}",
                             "-p", f"calib:={drive / 'calib.yaml'}", "-p", "device:=cpu", "-p", f"threads:={args.threads}", "-p", f"map_rate:={args.map_rate:g}"],
                            env=env, stdout=open(tmp / "node.log", "w"), stderr=subprocess.STDOUT)
    player = subprocess.Popen([sys.executable, "-m", "trav.ros.play", str(drive), "--rate", f"{args.hz / recorded_hz:g}",
                               "--stamps", "now", "--loop", "--wait", "120"],
                              env=env, stdout=open(tmp / "play.log", "w"), stderr=subprocess.STDOUT)
    # the first traversability image: the node is up and the player is playing
    while not lat and player.poll() is None and node.poll() is None:
        time.sleep(0.05)
    with lock:
        lat.clear()
    c0, p0, t0, load0 = cpu_seconds(node.pid), cpu_seconds(player.pid), time.monotonic(), os.getloadavg()[0]
    first = dict(diag[-1]) if diag else {}  # the node's counters as the timed window starts (1 Hz)
    time.sleep(args.seconds)
    c1, p1, t1 = cpu_seconds(node.pid), cpu_seconds(player.pid), time.monotonic()
    n_maps = sum(t0 <= t <= t1 for t in maps)
    last = diag[-1] if diag else {}
    in_window = {k: int(last.get(k, 0) - first.get(k, 0)) for k in ("frames", "dropped", "unpaired")}
    with lock:
        got = np.asarray(lat) * 1e3
    player.send_signal(signal.SIGINT)
    player.wait(timeout=30)
    time.sleep(0.5)
    node.send_signal(signal.SIGINT)
    node.wait(timeout=30)
    ex.shutdown()
    rx.destroy_node()
    rclpy.try_shutdown()
    log = (tmp / "node.log").read_text()
    summary = next((x for x in log.splitlines() if "shut down after" in x), "(no summary: see " + str(tmp) + ")")
    expected = args.seconds * args.hz
    print(f"drive: {drive} ({len(seq)} frames, recorded at {recorded_hz:.1f} Hz, played at {args.hz:g} Hz, looped)")
    print(f"camera {seq.calib.image_size[0]}x{seq.calib.image_size[1]}, checkpoint {ckpt.name}, node threads {args.threads}, "
          f"load average {load0:.2f} -> {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'messages':28s} image {W * H * 3 / 1e3:.0f} KB + cloud, {frame_kb:.0f} KB a frame at most; {profile}")
    print(f"{'frames received':28s} {len(got)} of ~{expected:.0f} published in {args.seconds:g} s")
    if len(got):
        p50, p90, p99 = np.percentile(got, [50, 90, 99])
        print(f"{'end-to-end latency ms':28s} p50 {p50:.1f}  p90 {p90:.1f}  p99 {p99:.1f}  max {got.max():.1f}")
    if last:
        print(f"{'node step ms (last 100)':28s} p50 {last['step_ms_p50']:.1f}  p90 {last['step_ms_p90']:.1f}   "
              f"(decode + predict + publish; pair complete to publish p50 {last['wait_ms_p50']:.1f}  p90 {last['wait_ms_p90']:.1f})")
        print(f"{'node map update ms':28s} p50 {last['map_ms_p50']:.1f}  p90 {last['map_ms_p90']:.1f}   (fusing the scan, after the image is out)")
        print(f"{'node map publish ms':28s} p50 {last.get('map_publish_ms_p50', float('nan')):.1f}  p90 {last.get('map_publish_ms_p90', float('nan')):.1f}   "
              f"(geometric layer + ~/map + ~/elevation; {n_maps} maps received in {args.seconds:g} s, map_rate "
              f"{args.map_rate:g} Hz)")
    print(f"{'node CPU use':28s} {100 * (c1 - c0) / (t1 - t0):.0f}% of one core (player: {100 * (p1 - p0) / (t1 - t0):.0f}%); "
          f"{1e3 * (c1 - c0) / max(1, len(got)):.0f} ms of CPU per frame processed (the budget at {args.hz:g} Hz: "
          f"{1e3 / args.hz:.0f} ms)")
    if last:
        print(f"{'node, in the timed window':28s} {in_window['frames']} frames, {in_window['dropped']} dropped, "
              f"{in_window['unpaired']} unpaired (from its diagnostics at 1 Hz)")
    print(f"{'node, whole run':28s} {summary.split(': ', 1)[-1]}")
    played = re.search(r"(\d+) frames published", (tmp / "play.log").read_text())
    print(f"{'player':28s} {played.group(1) if played else '?'} frames published over the whole run "
          "(an image and a scan each; the node's 'received' above counts the same run)")


if __name__ == "__main__":
    main()
