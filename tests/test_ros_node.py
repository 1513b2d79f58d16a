"""The live node against the real ROS 2 middleware (issue 20): ``trav.ros.play`` and
``trav.ros.node`` as separate processes on a tiny drive with a checkpoint trained here, a
collector node in this process. Skipped without rclpy (``pip install -e '.[ros]'``).

What it checks: outputs for >= 90% of the frames at the recorded rate; the traversability
image equals :class:`Predictor` on the same frame (< 1e-5) and the last OccupancyGrid equals a
:class:`TraversabilityMap` fed the same frames offline, cell for cell; stamps and frame ids
follow the inputs; each bad input is a warning naming the topic and the node keeps running;
no map from a scan without a pose; SIGINT ends it with status 0; a missing checkpoint or
calibration is a one-line error and status 1.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the ROS 2 tests need rclpy: pip install -e '.[ros]'")

from tests.conftest import write_folder_drive  # noqa: E402
from tests.ros_helpers import Collector, node_args, ros_env, start, wait_for  # noqa: E402
from tests.test_predictor import trained  # noqa: E402,F401  (the tiny checkpoint fixture)

N_FRAMES = 10  # at 2 Hz: 5 s of drive
CAM = (128, 96)


@pytest.fixture(scope="module")
def live(trained, tmp_path_factory):  # noqa: F811
    """The drive played once into a running node; the node stays up for the later tests."""
    from trav.datasets.folder import FolderDataset

    tmp = tmp_path_factory.mktemp("ros")
    root = write_folder_drive(tmp / "drive", seqs=("s0",), n_frames=N_FRAMES, W=CAM[0], H=CAM[1])
    col = Collector()
    node = start("trav.ros.node", *node_args(trained, root / "s0" / "calib.yaml"), log=tmp / "node.log")
    player = start("trav.ros.play", str(root / "s0"), "--wait", "90", log=tmp / "play.log")
    try:
        rc = player.wait(timeout=150)
        assert rc == 0, (tmp / "play.log").read_text() + (tmp / "node.log").read_text()
        wait_for(lambda: col.count("traversability") >= N_FRAMES, 10)
        wait_for(lambda: _settled(col), 15)  # the last map, and diagnostics sent after it
        seq = FolderDataset(root=str(root)).load_sequence("s0")
        yield SimpleNamespace(col=col, node=node, log=tmp / "node.log", seq=seq, ckpt=trained)
    finally:
        if node.poll() is None:
            node.send_signal(signal.SIGINT)
            try:
                node.wait(timeout=20)
            except subprocess.TimeoutExpired:
                node.kill()
        col.close()


def _settled(col) -> bool:
    """The node has published the map of its last frame and diagnostics that count it."""
    from trav.ros.diagnostics import diagnostics_values

    with col.lock:
        if not (col.got["traversability"] and col.got["map"] and col.got["diagnostics"]):
            return False
        last = max(_stamp(m) for m in col.got["traversability"])
        d = diagnostics_values(col.got["diagnostics"][-1])
        return abs(_stamp(col.got["map"][-1]) - last) < 1e-6 and d["map_updates"] >= len(col.got["traversability"])


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _frame_index(seq, t: float) -> int:
    i = int(np.argmin(np.abs(seq.timestamps - t)))
    assert abs(seq.timestamps[i] - t) < 1e-6, t
    return i


def _diag(col) -> dict:
    from trav.ros.diagnostics import diagnostics_values

    assert col.got["diagnostics"], "no diagnostics received"
    return diagnostics_values(col.got["diagnostics"][-1])


def _drive_outputs(live, name: str) -> list:
    return [m for m in live.col.got[name] if _stamp(m) <= live.seq.timestamps[-1] + 1e-6]


def test_outputs_arrive_for_the_frames_at_the_recorded_rate(live):
    stamps = {round(_stamp(m), 6) for m in _drive_outputs(live, "traversability")}
    assert len(stamps) >= 0.9 * N_FRAMES, (len(stamps), live.log.read_text())
    for name in ("overlay", "points"):
        assert len(_drive_outputs(live, name)) >= 0.9 * N_FRAMES, name
    assert live.col.got["map"] and live.col.got["elevation"]
    d = _diag(live.col)
    assert d["frames"] >= len(stamps) and d["skipped"] == 0 and d["no_pose"] == 0


def test_the_node_counts_its_inputs_and_sends_through_travs_fastdds_segment(live):
    from tests.test_ros_fastdds import MIB, shm_segments
    from trav.ros.fastdds import PROFILE

    d = _diag(live.col)
    # what the subscriptions got, beside what was paired: a lost message shows as fewer received
    assert d["images_received"] >= max(d["frames"], 0.9 * N_FRAMES) and d["scans_received"] >= 0.9 * N_FRAMES, d
    assert d["unpaired"] == d["unpaired_images"] + d["unpaired_scans"]
    assert f"Fast DDS profile: {PROFILE}" in live.log.read_text()
    if Path(f"/proc/{live.node.pid}/maps").is_file():
        assert max(shm_segments(live.node.pid)) >= 16 * MIB  # its outputs (a frame's three) fit many times


def test_traversability_equals_the_predictor_on_the_same_frame(live):
    from trav.deploy.predictor import Predictor
    from trav.tools.bag_messages import pointcloud2_to_points

    predictor = Predictor.from_checkpoint(live.ckpt, device="cpu")
    clouds = {round(_stamp(m), 6): m for m in _drive_outputs(live, "points")}
    for msg in _drive_outputs(live, "traversability"):
        frame = live.seq[_frame_index(live.seq, _stamp(msg))]
        ref = predictor(frame.image, frame.points, frame.calib)
        assert (msg.encoding, msg.height, msg.width) == ("32FC1", CAM[1], CAM[0])
        got = np.frombuffer(bytes(msg.data), dtype=">f4" if msg.is_bigendian else "<f4").reshape(CAM[1], CAM[0])
        assert np.abs(got - ref.prob).max() < 1e-5
        cloud = clouds[round(_stamp(msg), 6)]
        np.testing.assert_allclose(pointcloud2_to_points(cloud, "points"), frame.points, atol=0)
        names = [f.name for f in cloud.fields]
        assert names == ["x", "y", "z", "intensity", "traversability"]
        pp = np.frombuffer(bytes(cloud.data), dtype="<f4").reshape(-1, 5)[:, 4]
        np.testing.assert_allclose(pp, ref.point_prob, atol=1e-5)  # NaN where unseen, on both


def test_last_map_equals_the_offline_map_fed_the_same_frames(live):
    from trav.deploy.costmap import occupancy_values
    from trav.deploy.mapping import TraversabilityMap
    from trav.deploy.predictor import Predictor
    from trav.ros import params

    d = _diag(live.col)
    assert d["no_pose"] == 0
    processed = sorted({_frame_index(live.seq, _stamp(m)) for m in _drive_outputs(live, "traversability")})
    assert d["map_updates"] == len(processed)
    predictor = Predictor.from_checkpoint(live.ckpt, device="cpu")
    kw = params.map_kwargs({**params.defaults(), "device": "cpu"})
    offline = TraversabilityMap(**kw)
    for i in processed:  # the frames the node processed, in order (all of them when none dropped)
        frame = live.seq[i]
        offline.update(frame, predictor(frame.image, frame.points, frame.calib))
    grid = live.col.got["map"][-1]
    L = offline.layers()
    assert (grid.info.width, grid.info.height) == (offline.n, offline.n)
    assert grid.info.resolution == pytest.approx(offline.resolution)
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == pytest.approx(L["origin"], abs=1e-9)
    got = np.asarray(grid.data, dtype=np.int8).reshape(offline.n, offline.n)
    want = occupancy_values(L["trav"])
    assert (want >= 0).sum() > 100  # the map has content
    np.testing.assert_array_equal(got, want)


def test_stamps_and_frame_ids_follow_the_inputs(live):
    for msg in _drive_outputs(live, "traversability") + _drive_outputs(live, "overlay"):
        assert msg.header.frame_id == "camera"
        _frame_index(live.seq, _stamp(msg))
    for msg in _drive_outputs(live, "points"):
        assert msg.header.frame_id == "lidar"
    assert all(m.encoding == "rgb8" for m in live.col.got["overlay"])
    grid = live.col.got["map"][-1]
    assert grid.header.frame_id == "odom" and live.col.got["elevation"][-1].header.frame_id == "odom"
    last = max(_stamp(m) for m in _drive_outputs(live, "traversability"))
    assert _stamp(grid) == pytest.approx(last, abs=1e-6)


def _cloud(t: float, fields=("x", "y", "z", "intensity")):
    from trav.ros import convert as C

    pts = np.random.default_rng(0).uniform(-5, 5, (200, len(fields))).astype(np.float32)
    return C.cloud({f: pts[:, k] for k, f in enumerate(fields)}, C.header(t, "lidar"))


def _image(t: float, encoding: str = "rgb8"):
    from trav.ros import convert as C

    msg = C.rgb_image(np.full((CAM[1], CAM[0], 3), 100, np.uint8), C.header(t, "camera"))
    if encoding != "rgb8":
        msg.encoding = encoding
    return msg


def test_bad_input_is_a_warning_naming_the_topic_and_the_node_keeps_running(live):
    from sensor_msgs.msg import Image, PointCloud2

    col, log = live.col, live.log
    img, cloud = col.pub("/camera/image", Image), col.pub("/lidar/points", PointCloud2)
    assert wait_for(lambda: img.get_subscription_count() > 0 and cloud.get_subscription_count() > 0, 20)
    n_maps = col.count("map")

    def send_and_expect(image, scan, text: str) -> None:
        if image is not None:
            img.publish(image)
        if scan is not None:
            cloud.publish(scan)
        assert wait_for(lambda: text in log.read_text(), 20), (text, log.read_text()[-3000:])

    send_and_expect(_image(100.0, "16UC1"), _cloud(100.0), "/camera/image: image encoding '16UC1' is not supported")
    send_and_expect(_image(101.0), _cloud(101.0, ("a", "b", "c")), "/lidar/points: PointCloud2 has no x/y/z field")
    send_and_expect(_image(102.0), _cloud(103.0), "/camera/image: stamp 102.000 s has no /lidar/points message within")
    # a good pair long after the drive's odometry ended: processed, but no pose -> no map
    send_and_expect(_image(104.0), _cloud(104.0), "/odom: no pose at the scan's stamp 104.000 s")
    assert wait_for(lambda: any(abs(_stamp(m) - 104.0) < 1e-6 for m in col.got["traversability"]), 10)
    assert live.node.poll() is None
    time.sleep(1.2)
    assert col.count("map") == n_maps  # nothing published from a scan without a pose
    d = _diag(col)
    assert d["skipped"] >= 2 and d["unpaired"] >= 1 and d["no_pose"] >= 1


def test_sigint_shuts_the_node_down_cleanly(live):
    live.node.send_signal(signal.SIGINT)
    assert live.node.wait(timeout=30) == 0
    text = live.log.read_text()
    assert "trav.ros.node: shut down after" in text and "Traceback" not in text


@pytest.mark.parametrize("what", ["checkpoint", "calib"])
def test_a_missing_file_is_a_one_line_error(live, tmp_path, what):
    paths = {"checkpoint": live.ckpt, "calib": tmp_path / "calib.yaml"}
    if what == "calib":
        paths["calib"] = tmp_path / "nowhere" / "calib.yaml"
    else:
        paths["checkpoint"] = tmp_path / "nowhere.ckpt"
        (tmp_path / "calib.yaml").write_text("K: [[1, 0, 1], [0, 1, 1], [0, 0, 1]]\n")
    r = subprocess.run([sys.executable, "-m", "trav.ros.node", *node_args(paths["checkpoint"], paths["calib"])],
                       env=ros_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 1
    errors = [x for x in r.stderr.splitlines() if x.startswith("trav: error: ")]
    assert len(errors) == 1 and str(Path(paths[what])) in errors[0] and "Traceback" not in r.stderr, r.stderr
