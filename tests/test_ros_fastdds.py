"""trav's Fast DDS profile (trav/ros/fastdds.py): when it is applied and when the user's choice
stands, that the shipped XML says what docs/ros2.md says, and, over the real middleware, that a
process which applied it sends through a 16 MiB shared-memory segment (Fast DDS's is 512 KiB,
which frames bigger than it overflow: the messages lost in bench/ros_transport.py) and that
frames bigger than 512 KiB then all reach a best-effort subscriber."""

from __future__ import annotations

import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from trav.errors import ConfigError
from trav.ros.fastdds import PROFILE, PROFILE_VARS, apply_profile

MIB = 1 << 20


def test_the_shipped_profile_is_applied_by_default(tmp_path):
    env = {}
    line = apply_profile(env, cwd=tmp_path)
    assert {k: env[k] for k in PROFILE_VARS} == {k: str(PROFILE) for k in PROFILE_VARS}
    assert str(PROFILE) in line and "TRAV_ROS_FASTDDS_PROFILE=0" in line


@pytest.mark.parametrize("env, says", [
    ({"TRAV_ROS_FASTDDS_PROFILE": "0"}, "none of trav's"),
    ({"TRAV_ROS_FASTDDS_PROFILE": "off"}, "none of trav's"),
    ({"FASTRTPS_DEFAULT_PROFILES_FILE": "/robot/fastdds.xml"}, "the user's"),
    ({"FASTDDS_DEFAULT_PROFILES_FILE": "/robot/fastdds.xml"}, "the user's"),
    ({"SKIP_DEFAULT_XML": "1"}, "SKIP_DEFAULT_XML"),
    ({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, "rmw_cyclonedds_cpp"),
])
def test_the_users_choice_stands(tmp_path, env, says):
    before = dict(env)
    assert says in apply_profile(env, cwd=tmp_path)
    assert env == before  # nothing set, nothing overwritten


def test_a_profile_in_the_working_directory_stands_and_another_file_can_be_named(tmp_path):
    (tmp_path / "DEFAULT_FASTRTPS_PROFILES.xml").write_text("<profiles/>")
    env = {}
    assert "the user's" in apply_profile(env, cwd=tmp_path) and env == {}
    mine = tmp_path / "mine.xml"
    mine.write_text("<profiles/>")
    env = {"TRAV_ROS_FASTDDS_PROFILE": str(mine), "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}
    apply_profile(env, cwd=tmp_path / "elsewhere")
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(mine)
    with pytest.raises(ConfigError, match="TRAV_ROS_FASTDDS_PROFILE=.*nope.xml: no such Fast DDS profile"):
        apply_profile({"TRAV_ROS_FASTDDS_PROFILE": str(tmp_path / "nope.xml")}, cwd=tmp_path / "elsewhere")


def test_the_profile_is_a_16_mib_shared_memory_segment_plus_udp_as_the_default_participant():
    ns = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.parse(PROFILE).getroot()
    desc = {d.find("p:transport_id", ns).text: d for d in root.iterfind("p:transport_descriptors/p:transport_descriptor", ns)}
    kinds = {k: d.find("p:type", ns).text for k, d in desc.items()}
    assert sorted(kinds.values()) == ["SHM", "UDPv4"]  # UDP kept: other machines still reach the node
    shm = next(d for d in desc.values() if d.find("p:type", ns).text == "SHM")
    assert int(shm.find("p:segment_size", ns).text) == 16 * MIB
    part = root.find("p:participant", ns)
    assert part.get("is_default_profile") == "true"
    assert [t.text for t in part.iterfind("p:rtps/p:userTransports/p:transport_id", ns)] == list(desc)
    # without this Fast DDS adds its own 512 KiB segment beside it (rmw_fastrtps issue 576)
    assert part.find("p:rtps/p:useBuiltinTransports", ns).text == "false"


# ---- over the real middleware -----------------------------------------------------------------
# Both ends are subprocesses, so each one's profile is its own environment's (Fast DDS reads the
# file once per process): the subscriber always has Fast DDS's defaults.

PUBLISHER = r"""
import sys, time
import numpy as np
from trav.ros.fastdds import apply_profile
apply_profile()
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image, PointCloud2
from trav.ros import convert as C

n, hz = int(sys.argv[1]), float(sys.argv[2])
rgb = np.zeros((192, 320, 3), np.uint8)
pts = np.ones((30000, 4), np.float32)  # 480 KB: with the 184 KB image a frame is 664 KB > 512 KiB
cols = {k: pts[:, i] for i, k in enumerate(("x", "y", "z", "intensity"))}
rclpy.init()
node = rclpy.create_node("trav_test_large_frames")
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)  # as the player's
pi = node.create_publisher(Image, "/camera/image", qos)
pc = node.create_publisher(PointCloud2, "/lidar/points", qos)
deadline = time.monotonic() + 60
while (pi.get_subscription_count() == 0 or pc.get_subscription_count() == 0) and time.monotonic() < deadline:
    time.sleep(0.05)
time.sleep(1.0)  # the subscriber's side of the match
for k in range(n):
    hdr = C.header(1000.0 + k, "camera")
    pi.publish(C.rgb_image(rgb, hdr))
    pc.publish(C.cloud(cols, hdr))
    time.sleep(1.0 / hz)
print("published", n, flush=True)
sys.stdin.readline()  # stays up (its memory maps are read) until the test says
node.destroy_node()  # leaves the graph at once: the subscriber stops when it sees that
rclpy.try_shutdown()
"""

SUBSCRIBER = r"""
import json, os, sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image, PointCloud2

rclpy.init()
node = rclpy.create_node("trav_test_large_frames_rx")
got = {"image": set(), "cloud": set()}
qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)  # as the node's inputs: best effort
node.create_subscription(Image, "/camera/image", lambda m: got["image"].add(m.header.stamp.sec), qos)
node.create_subscription(PointCloud2, "/lidar/points", lambda m: got["cloud"].add(m.header.stamp.sec), qos)
seen, deadline = False, time.monotonic() + 120
while time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.1)
    up = node.count_publishers("/camera/image") > 0
    if seen and not up:
        break  # the publisher is gone: everything it sent has arrived or is lost
    seen = seen or up
print(json.dumps({k: len(v) for k, v in got.items()}), flush=True)
os._exit(0)  # the count is out; rclpy's teardown once spun at 95% CPU past the test's timeout
"""


def shm_segments(pid: int) -> list[int]:
    """Sizes of the Fast DDS shared-memory segments (``/dev/shm/fastrtps_<id>``, not the
    ``port`` queues) process ``pid`` has mapped: its own and those of the processes it reads."""
    out = set()
    for line in Path(f"/proc/{pid}/maps").read_text().splitlines():
        parts = line.split()
        path = parts[-1] if len(parts) >= 6 else ""
        if path.startswith("/dev/shm/fastrtps_") and "port" not in Path(path).name:
            out.add(path)
    return [Path(p).stat().st_size for p in out if Path(p).exists()]


@pytest.mark.parametrize("profile", ["trav", "off"])
def test_frames_over_512_kib_all_arrive_through_travs_segment(profile):
    pytest.importorskip("rclpy", reason="the ROS 2 tests need rclpy: pip install -e '.[ros]'")
    if not Path("/proc/self/maps").is_file() or not Path("/dev/shm").is_dir():
        pytest.skip("reads /proc/<pid>/maps and /dev/shm (Linux)")
    import json

    from tests.ros_helpers import REPO, ros_env

    n = 20
    env = ros_env()
    for k in PROFILE_VARS:
        env.pop(k, None)
    run = dict(env=env, cwd=str(REPO), text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER], **{**run, "env": {**env, "TRAV_ROS_FASTDDS_PROFILE": "0"}})
    pub = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(n), "5"], stdin=subprocess.PIPE,
                           **{**run, "env": {**env, "TRAV_ROS_FASTDDS_PROFILE": "" if profile == "trav" else "0"}})
    try:
        line = pub.stdout.readline()
        assert line.split() == ["published", str(n)], line + pub.communicate(timeout=30)[0]
        sizes = shm_segments(pub.pid)
        time.sleep(1.0)  # the last frame's delivery
    finally:
        out = pub.communicate("\n", timeout=60)[0]
    sub_out = sub.communicate(timeout=60)[0]
    assert pub.returncode == 0 and sub.returncode == 0, out + sub_out
    got = json.loads(sub_out.strip().splitlines()[-1])
    if profile == "trav":
        assert max(sizes) >= 16 * MIB, sizes  # the profile's segment (beside it rmw's own 512 KiB one)
        # nothing lost: a 664 KB frame fits the 16 MiB segment many times over
        assert got == {"image": n, "cloud": n}, got
    else:
        assert sizes and max(sizes) < MIB, sizes  # Fast DDS's 512 KiB: the frame does not fit
        # how many are lost then depends on timing (bench/ros_transport.py counts it): no assert
