"""What the ROS 2 tests share: an isolated ROS environment per test process, the node and the
player as subprocesses, and a collector node (in the test process, its own rclpy context)
that records what the node publishes and publishes test messages into it.

Isolation: ``ROS_DOMAIN_ID`` from the test process's pid (1..100) and localhost-only
discovery (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, Jazzy's name; the deprecated
``ROS_LOCALHOST_ONLY`` is removed so rcl does not warn and ignore the range), so parallel
runs never see each other.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def ros_env() -> dict[str, str]:
    """The environment of the test's ROS processes (also applied to this process)."""
    env = dict(os.environ)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.update(ROS_DOMAIN_ID=str(1 + os.getpid() % 100), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               OMP_NUM_THREADS="1", PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]))
    return env


def use_ros_env() -> None:
    """Apply :func:`ros_env`'s ROS variables to this process (before its rclpy context starts)."""
    env = ros_env()
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        os.environ[k] = env[k]


def start(module: str, *args: str, log: Path) -> subprocess.Popen:
    """``python -m module args`` with :func:`ros_env`, stdout and stderr into ``log``."""
    fh = open(log, "w")  # noqa: SIM115 - closed by the process's end (the child holds it)
    return subprocess.Popen([sys.executable, "-m", module, *args], stdout=fh, stderr=subprocess.STDOUT,
                            env=ros_env(), cwd=str(REPO))


def node_args(ckpt: Path, calib: Path, *more: str) -> list[str]:
    return ["--ros-args", "-p", f"checkpoint:={ckpt}", "-p", f"calib:={calib}", "-p", "device:=cpu",
            "-p", "map_rate:=0.0", *more]


def wait_for(cond, timeout: float, step: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(step)
    return bool(cond())


class Collector:
    """An rclpy node in its own context, spun in a thread: ``self.got[name]`` lists the
    messages received on the node's outputs (reliable QoS, deep queues); ``pub(topic, type)``
    makes a publisher into the node's inputs."""

    OUTPUTS = {"traversability": ("sensor_msgs.msg", "Image"), "overlay": ("sensor_msgs.msg", "Image"),
               "points": ("sensor_msgs.msg", "PointCloud2"), "map": ("nav_msgs.msg", "OccupancyGrid"),
               "elevation": ("sensor_msgs.msg", "PointCloud2"),
               "diagnostics": ("diagnostic_msgs.msg", "DiagnosticArray")}

    def __init__(self, ns: str = "/trav"):
        import importlib

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        use_ros_env()
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("trav_test_collector", context=self.context)
        self.got: dict[str, list] = {k: [] for k in self.OUTPUTS}
        self.lock = threading.Lock()
        for name, (mod, cls) in self.OUTPUTS.items():
            latched = name in ("map", "elevation")
            qos = QoSProfile(depth=1 if latched else 100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            msg_type = getattr(importlib.import_module(mod), cls)
            self.node.create_subscription(msg_type, f"{ns}/{name}", lambda m, n=name: self._store(n, m), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _store(self, name: str, msg) -> None:
        with self.lock:
            self.got[name].append(msg)

    def count(self, name: str) -> int:
        with self.lock:
            return len(self.got[name])

    def pub(self, topic: str, msg_type):
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        return self.node.create_publisher(msg_type, topic, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
