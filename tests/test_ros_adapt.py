"""``adapt:=true`` against the real ROS 2 middleware (issue 21, part 4): ``trav.ros.play`` and
``trav.ros.node`` as separate processes on the tiny drive of ``tests/test_ros_node.py``, the
node learning while it predicts. Skipped without rclpy (``pip install -e '.[ros]'``).

What it checks: the node's learner was fed the frames the node processed (never more), labelled
them and ran gradient steps (``~/diagnostics``); a probe frame sent after the drive is predicted
with the handed-over weights (``adapt_prediction_weights``) and differs from the starting
checkpoint's prediction of it; SIGINT saves the adapted checkpoint to ``adapt_save`` and logs
where; it loads with ``load_network``, differs from the start, and predicts the probe exactly as
the node did. Plus the parameters (defaults from conf/, the unset values, a bad labeler).
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the ROS 2 tests need rclpy: pip install -e '.[ros]'")

from tests.conftest import write_folder_drive  # noqa: E402
from tests.ros_helpers import Collector, node_args, start, wait_for  # noqa: E402
from tests.test_predictor import trained  # noqa: E402,F401  (the tiny checkpoint fixture)
from tests.test_ros_node import CAM, N_FRAMES, _stamp  # noqa: E402
from trav.errors import ConfigError  # noqa: E402
from trav.ros import params as P  # noqa: E402

PROBE_T = 300.0  # far after the drive: no odometry there, so the probe is never fed to the learner


def _diag(col) -> dict:
    from trav.ros.diagnostics import diagnostics_values

    with col.lock:
        return diagnostics_values(col.got["diagnostics"][-1]) if col.got["diagnostics"] else {}


def _probs(msg) -> np.ndarray:
    return np.frombuffer(bytes(msg.data), dtype=">f4" if msg.is_bigendian else "<f4").reshape(CAM[1], CAM[0])


def test_the_node_adapts_while_driving_and_saves_the_adapted_checkpoint(trained, tmp_path):  # noqa: F811
    import torch

    from trav.datasets.folder import FolderDataset
    from trav.deploy.checkpoint import load_network
    from trav.deploy.predictor import Predictor
    from trav.ros import convert as C

    root = write_folder_drive(tmp_path / "drive", seqs=("s0",), n_frames=N_FRAMES, W=CAM[0], H=CAM[1])
    saved = tmp_path / "out" / "adapted.ckpt"
    col = Collector()
    log = tmp_path / "node.log"
    node = start("trav.ros.node", *node_args(
        trained, root / "s0" / "calib.yaml", "-p", "adapt:=true", "-p", "adapt_labeler:=footprint",
        "-p", "adapt_overrides:=labeler.horizon_s=1.0", "-p", "adapt_steps_per_s:=4.0", "-p", "adapt_lr:=0.001",
        "-p", "adapt_publish_every:=1", "-p", "adapt_batch_size:=2", "-p", f"adapt_save:={saved}",
        "-p", "diagnostics_rate:=5.0"), log=log)
    try:
        player = start("trav.ros.play", str(root / "s0"), "--wait", "90", log=tmp_path / "play.log")
        assert player.wait(timeout=150) == 0, (tmp_path / "play.log").read_text() + log.read_text()
        wait_for(lambda: col.count("traversability") >= N_FRAMES, 10)

        # the learner settles: the budget the drive paid for is spent (no step for 1 s), its last
        # weights handed over, every fused frame fed and labelled but the last (no look-ahead)
        seen = {"steps": -1, "since": 0.0}

        def settled() -> bool:
            d = _diag(col)
            if not d or d["adapt_steps"] != seen["steps"]:
                seen.update(steps=d.get("adapt_steps", -1), since=time.monotonic())
                return False
            return d["adapt_steps"] > 0 and d["adapt_weight_version"] == d["adapt_steps"] \
                and d["adapt_frames_fed"] == d["map_updates"] and d["adapt_frames_waiting"] <= 2 \
                and time.monotonic() - seen["since"] > 1.0
        assert wait_for(settled, 40), (_diag(col), log.read_text()[-3000:])
        d = _diag(col)
        text = log.read_text()
        assert "adapt: learning while driving from step 0, labeler footprint" in text, text
        # fed only what the node processed and fused (causality: nothing it has not received)
        assert 0.9 * N_FRAMES <= d["adapt_frames_fed"] == d["map_updates"] <= d["frames"] <= d["images_received"]
        assert d["adapt_frames_labelled"] >= 6 and d["adapt_replay"] == d["adapt_frames_labelled"]
        assert d["adapt_handovers"] >= 1 and d["adapt_failed"] == 0 and np.isfinite(d["adapt_loss_last"])

        # a probe frame (the drive's first) after the hand-overs: predicted with the adapted weights
        frame = FolderDataset(root=str(root)).load_sequence("s0")[0]
        from sensor_msgs.msg import Image, PointCloud2

        img, cloud = col.pub("/camera/image", Image), col.pub("/lidar/points", PointCloud2)
        assert wait_for(lambda: img.get_subscription_count() > 0 and cloud.get_subscription_count() > 0, 20)
        pts = frame.points
        img.publish(C.rgb_image(frame.image, C.header(PROBE_T, "camera")))
        cloud.publish(C.cloud({k: pts[:, j] for j, k in enumerate(("x", "y", "z", "intensity"))},
                              C.header(PROBE_T, "lidar")))

        def probe():
            with col.lock:
                return next((m for m in col.got["traversability"] if abs(_stamp(m) - PROBE_T) < 1e-6), None)
        assert wait_for(lambda: probe() is not None, 20), log.read_text()[-3000:]
        n = col.count("diagnostics")
        assert wait_for(lambda: col.count("diagnostics") > n + 1, 10)
        d = _diag(col)
        version = d["adapt_weight_version"]
        assert d["adapt_prediction_weights"] == version == d["adapt_steps"] > 0  # no step since: nothing was fed
        got = _probs(probe())
        start_pred = Predictor.from_checkpoint(trained, device="cpu")(frame.image, frame.points, frame.calib)
        assert np.abs(got - start_pred.prob).max() > 1e-3  # the published traversability changed

        node.send_signal(signal.SIGINT)
        assert node.wait(timeout=60) == 0, log.read_text()[-3000:]
        text = log.read_text()
        assert f"adapted checkpoint (step {int(version)}) saved to {saved.resolve()}" in text, text[-3000:]
        assert "Traceback" not in text
    finally:
        if node.poll() is None:
            node.kill()
        col.close()

    net, start_net = load_network(saved), load_network(trained)
    assert net.model_cfg == start_net.model_cfg
    changed = [k for k, v in net.model.state_dict().items()
               if v.dtype.is_floating_point and not torch.equal(v, start_net.model.state_dict()[k])]
    assert changed  # the weights moved
    assert torch.load(str(saved), weights_only=True)["trav_online"]["step"] == int(version)
    again = Predictor.from_checkpoint(saved, device="cpu")(frame.image, frame.points, frame.calib)
    assert np.abs(got - again.prob).max() < 1e-5  # the node's probe prediction is the saved network's


def test_adapt_parameters_default_from_conf_and_check_their_values():
    from omegaconf import OmegaConf

    d, desc = P.defaults(), P.descriptions()
    conf = OmegaConf.load(P.CONF)
    assert d["adapt"] is False and d["adapt_save"] == "" and d["adapt_labeler"] == conf.ros.adapt_labeler
    assert d["adapt_steps_per_s"] == conf.adapt.steps_per_s and d["adapt_replay"] == conf.adapt.replay
    assert set(d) == set(desc)  # every parameter is described
    kw = P.learner_kwargs(d)  # conf's nulls are the unset values, back to None
    assert kw["labels_per_s"] is None and kw["horizon_s"] is None and kw["n_future"] is None
    assert kw["frame_poses"] is False and kw["weight_decay"] == conf.train.weight_decay
    with pytest.raises(ConfigError, match="parameter adapt_labeler: 'nope' is no labeler; available: .*footprint"):
        P.build_labeler({**d, "adapt_labeler": "nope"})
    with pytest.raises(ConfigError, match="parameter adapt_overrides: "):
        P.build_labeler({**d, "adapt_labeler": "footprint", "adapt_overrides": "labeler.nonsense_key=1"})
    with pytest.raises(ConfigError, match="parameter adapt_policy"):
        P.learner_kwargs({**d, "adapt_policy": "lifo"})
    lab = P.build_labeler({**d, "adapt_labeler": "footprint", "adapt_overrides": "labeler.horizon_s=2 dataset.footprint.radius=0.4"})
    assert lab.horizon_s == 2.0 and lab.footprint.radius == 0.4


def test_without_adapt_the_node_has_no_learner_values():
    """The default node publishes no adapt_* diagnostics (the node tests' diagnostics stay as they were)."""
    from types import SimpleNamespace

    from trav.ros.diagnostics import Stats, diagnostics_msg, diagnostics_values
    from trav.ros.pairing import PairQueue

    node = SimpleNamespace(stats=Stats(), pairs=PairQueue(0.05, 4), get_fully_qualified_name=lambda: "/trav")
    from builtin_interfaces.msg import Time

    vals = diagnostics_values(diagnostics_msg(node, Time()))
    assert vals and not any(k.startswith("adapt_") for k in vals)
