"""The online learner (issue 21): it adapts a network trained on another world, reads only what
the stream delivered, keeps its buffers bounded, hands weights over atomically and continues
from its own checkpoint.

Two tiny folder worlds (96x64 camera, ground and sky in flat noisy colours, a 10 Hz trajectory
driving straight): in world A the ground is brown and the sky blue, in world B the colours are
swapped. A network the learner trains from scratch on A (the "other world") therefore calls
B's sky traversable and its ground not: a poor start that adaptation on B must fix.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
import yaml

from tests.conftest import write_folder_drive
from tests.test_module import tiny_cfg
from trav.data import Sequence
from trav.datasets.folder import FolderDataset
from trav.deploy.checkpoint import load_network
from trav.deploy.online import OnlineLearner
from trav.deploy.predictor import Predictor
from trav.deploy.stream import FrameRing, ReplayBuffer
from trav.labelers.footprint import FootprintLabeler
from trav.metrics import best_f1_metrics
from trav.stages.context import Footprint

W, H = 96, 64
BROWN, BLUE = (110, 90, 60), (120, 170, 230)
N_FUTURE = 30  # poses of look-ahead (3 s at 10 Hz)
KW = {"device": "cpu", "lr": 1e-3, "frame_poses": False, "publish_every": 5}


def write_world(root: Path, ground, sky, seqs) -> list[Sequence]:
    """A folder world of 12-frame drives whose GT is ground 1 / sky 0 (no ignore but void)."""
    write_folder_drive(root, seqs=seqs, n_frames=12, W=W, H=H)
    (root / "classes.yaml").write_text(yaml.safe_dump(
        {"names": {0: "void", 1: "ground", 2: "box", 3: "sky"}, "traversable": ["ground"], "ignore": ["void"]}))
    rng = np.random.default_rng(1)
    for s in seqs:
        for f in sorted((root / s / "images").iterdir()):
            img = np.zeros((H, W, 3), np.float32)
            img[: H // 2], img[H // 2 :] = sky, ground
            img += rng.normal(0, 12, img.shape)
            cv2.imwrite(str(f), np.clip(img, 0, 255).astype(np.uint8)[..., ::-1])
    return FolderDataset(root=str(root)).sequences("all")


def drive(learner: OnlineLearner, seq: Sequence, steps_per_frame: int, *, on_deliver=None) -> None:
    """Replay ``seq`` as a stream: the odometry poses up to each frame's time, then the frame,
    then one tick of labeling and ``steps_per_frame`` gradient steps; the drive's poses after
    its last frame at the end (the robot drives on)."""
    traj, k = seq.trajectory, 0
    for i in range(len(seq)):
        t = seq.timestamps[i]
        while k < len(traj.times) and traj.times[k] <= t:
            learner.push_pose(traj.times[k], traj.poses[k])
            k += 1
        if on_deliver:
            on_deliver(t, i)
        learner.push(seq[i])
        learner.step(steps_per_frame)
    if on_deliver:
        on_deliver(traj.times[-1], len(seq) - 1)
    while k < len(traj.times):
        learner.push_pose(traj.times[k], traj.poses[k])
        k += 1
    learner.step(steps_per_frame)


def iou_at(predictor: Predictor, seq: Sequence, threshold: float = 0.5) -> tuple[float, float]:
    """(IoU of the traversable class at ``threshold``, IoU at the best-F1 threshold) on GT."""
    inter = union = 0
    scores, gts = [], []
    for f in seq:
        p = predictor(f.image, f.points, f.calib).prob
        v = f.gt != 255
        pr, g = p[v] >= threshold, f.gt[v] == 1
        inter, union = inter + int((pr & g).sum()), union + int((pr | g).sum())
        scores.append(p[v])
        gts.append(f.gt[v])
    return inter / max(union, 1), best_f1_metrics(np.concatenate(scores), np.concatenate(gts))["iou"]


@pytest.fixture(scope="module")
def worlds(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("online")
    A = write_world(tmp / "A", BROWN, BLUE, ("a0",))
    B = write_world(tmp / "B", BLUE, BROWN, ("b0", "b1"))
    return tmp, A, B


@pytest.fixture(scope="module")
def ours(worlds):
    """The default labeler, ``ours`` with the offline backends, as a run builds it."""
    from tests.test_run import compose_cfg
    from trav.stages.context import RunContext
    from trav.stages.label import build_labeler

    tmp = worlds[0]
    cfg = compose_cfg(["labeler=ours", "dataset=folder", f"dataset.root={tmp / 'A'}",
                       f"dataset.footprint.n_future={N_FUTURE}", "features.device=cpu"])
    return build_labeler(RunContext(cfg, tmp / "run"))


@pytest.fixture(scope="module")
def other_world(worlds, ours):
    """A checkpoint the learner trained from scratch on world A."""
    tmp, A, _ = worlds
    learner = OnlineLearner.from_scratch(tiny_cfg("dual_stream"), (W, H), ours, seed=0, **KW)
    drive(learner, A[0], 4)
    assert learner.stats["frames_labelled"] == len(A[0]) and learner.step_count >= 20
    return learner.save(tmp / "a.ckpt")


def footprint_labeler() -> FootprintLabeler:
    return FootprintLabeler(footprint=Footprint(1.0, 0.5, N_FUTURE))


def test_adapting_beats_the_frozen_network_on_held_out_frames(worlds, ours, other_world):
    _, A, B = worlds
    frozen = Predictor.from_checkpoint(other_world, device="cpu")
    assert iou_at(frozen, A[0])[0] > 0.8  # it learned world A ...
    frozen_iou = iou_at(frozen, B[1])  # ... and fails on B's held-out drive
    learner = OnlineLearner.from_checkpoint(other_world, ours, **KW)
    start, labelled = learner.step_count, learner.stats["frames_labelled"]  # A's, carried on
    drive(learner, B[0], 4)  # fixed budget: 4 steps per frame once labels exist
    learner.publish()
    assert learner.stats["frames_labelled"] - labelled == len(B[0]) and learner.step_count - start == 28
    adapted_iou = iou_at(learner.predictor, B[1])
    assert frozen_iou[0] < 0.1 and adapted_iou[0] > frozen_iou[0] + 0.5, (frozen_iou, adapted_iou)
    assert adapted_iou[1] > frozen_iou[1] + 0.2, (frozen_iou, adapted_iou)  # at the best-F1 threshold too


class Recording:
    """A labeler wrapper that checks, at every call, that the sequence it is handed holds only
    delivered frames and poses, and keeps each label by frame id."""

    def __init__(self, inner, delivered: dict):
        self.inner, self.delivered, self.labels = inner, delivered, {}
        self.footprint, self.horizon_s = inner.footprint, getattr(inner, "horizon_s", None)

    def label(self, seq, frame):
        t = self.delivered["t"]
        assert seq.trajectory.times[-1] <= t + 1e-9  # no pose from the future
        assert seq.timestamps[-1] <= t + 1e-9 and frame.timestamp <= t  # no frame from the future
        assert seq[frame.index] is frame  # the view's frame is the one labelled
        out = self.inner.label(seq, frame)
        self.labels[frame.frame_id] = (out, self.delivered["ended"])
        return out


def test_causality_the_learner_reads_only_what_the_stream_delivered(worlds, other_world):
    _, _, B = worlds
    src = B[0]
    read: list[int] = []

    def loader(i):  # the instrumented stream: every frame read is recorded
        read.append(i)
        return src.loader(i)

    seq = Sequence(src.name, src.calib, src.frame_ids, src.timestamps, src.trajectory, loader)
    delivered = {"t": -np.inf, "i": -1, "ended": False}
    labeler = Recording(footprint_labeler(), delivered)
    learner = OnlineLearner.from_checkpoint(other_world, labeler, ring=32, **KW)

    def on_deliver(t, i):
        assert not read or max(read) <= delivered["i"]  # the learner never asked for more
        if i == len(seq) - 1 and t > seq.timestamps[-1]:
            delivered["ended"] = True
        delivered.update(t=t, i=i)

    drive(learner, seq, 1, on_deliver=on_deliver)
    assert max(read) == len(seq) - 1 and read == sorted(read)  # each frame once, in order
    assert len(labeler.labels) == len(seq) == learner.replay.seen
    # a frame is labelled once its look-ahead arrived (most while the drive is on, the last ones
    # when the poses after the last frame come): each label is the offline label exactly
    early = [fid for fid, (_, late) in labeler.labels.items() if not late]
    assert len(early) >= 4
    full = FolderDataset(root=str(worlds[0] / "B")).sequences("all")[0]
    offline = footprint_labeler()
    for fid in labeler.labels:
        i = full.frame_ids.index(fid)
        ref = offline.label(full, full[i])
        np.testing.assert_array_equal(labeler.labels[fid][0].dense, ref.dense)


def test_a_frame_waits_for_its_look_ahead():
    ring = FrameRing(8, frame_poses=False)
    T = np.eye(4)
    frame = type("F", (), {"timestamp": 1.0})()
    for k in range(5):
        ring.push_pose(0.8 + 0.1 * k, T)  # up to 1.2 s: two poses after the frame
    assert not ring.ready(frame, 3, None) and not ring.ready(frame, 10, 0.5)
    ring.push_pose(1.3, T)
    assert ring.ready(frame, 3, None)  # three poses after it
    ring.push_pose(1.5, T)
    assert ring.ready(frame, 10, 0.5)  # or the horizon reached
    ring.push_pose(1.4, T)  # out of order: refused
    assert ring.out_of_order == 1 and list(ring.pose_times)[-1] == 1.5


def test_poses_ahead_of_the_frames_survive_an_empty_ring():
    """The ROS node hands a frame over once its odometry has passed the frame's stamp: the
    poses after the next frame may arrive before it. Labelling the last waiting frame must not
    drop them (the next frame's look-ahead), nor the poses of a frame a pose already passed."""
    ring = FrameRing(8, frame_poses=False)
    T = np.eye(4)
    frame = type("F", (), {"timestamp": 1.0, "sequence": "live", "pose": T})
    first, second = frame(), frame()
    second.timestamp = 1.5
    ring.push(first)
    for k in range(12):  # odometry to 2.1 s: past the next frame, which is not delivered yet
        ring.push_pose(1.0 + 0.1 * k, T)
    ring.remove(first)  # labelled: the ring is empty
    ring.push(second)
    assert ring.poses_after(1.5) == 6 and min(ring.pose_times) <= 1.5  # 1.6 .. 2.1 kept, and one before
    assert ring.ready(second, 6, None) and not ring.ready(second, 7, None)


@pytest.mark.parametrize("policy", ["fifo", "reservoir"])
def test_replay_buffer_stays_within_its_bound(policy):
    buf = ReplayBuffer(5, policy, seed=0)
    for i in range(100):
        buf.add({"i": i})
        assert len(buf) <= 5
    kept = sorted(it["i"] for it in buf.items)
    assert len(kept) == len(set(kept)) == 5 and buf.seen == 100
    if policy == "fifo":
        assert kept == [95, 96, 97, 98, 99]
    else:
        assert kept != [95, 96, 97, 98, 99] and min(kept) < 80  # old items survive
    assert len(buf.sample(3)) == 3 and len(buf.sample(10)) == 5


def test_learner_buffers_stay_within_their_bounds(worlds, other_world):
    _, _, B = worlds
    # a ring shorter than the look-ahead: frames leave it unlabelled, counted
    short = OnlineLearner.from_checkpoint(other_world, footprint_labeler(), ring=3, replay=2, **KW)
    sizes = []
    orig = short.step

    def step(n=None, **kw):
        out = orig(n, **kw)
        r = short.ring
        sizes.append((len(r), len(short.replay), len(r.pose_times),
                      r.pose_times[1] if len(r) and len(r.pose_times) > 1 else None,
                      r.frames[0].timestamp if len(r) else None))
        return out

    short.step = step
    drive(short, B[0], 1)
    assert max(s[0] for s in sizes) <= 3 and max(s[1] for s in sizes) <= 2
    # poses older than the oldest waiting frame are dropped (one at or before it is kept)
    assert all(s[3] is None or s[3] > s[4] for s in sizes)
    s = short.summary()
    new = s["frames_labelled"] - 12  # the count goes on from world A's 12 frames
    assert s["evicted_unlabelled"] > 0 and new + s["evicted_unlabelled"] == len(B[0])


def test_weight_handover_is_atomic_under_concurrent_prediction(worlds, other_world, tmp_path):
    _, _, B = worlds
    frames = [B[0][i] for i in range(len(B[0]))]
    learner = OnlineLearner.from_checkpoint(other_world, footprint_labeler(), steps_per_s=40.0,
                                            **{**KW, "publish_every": 1})
    published, start = [learner.predictor.model], learner.step_count
    inner = learner._publish_locked

    def record():
        inner()
        published.append(learner.predictor.model)

    learner._publish_locked = record
    preds, stop = [], threading.Event()
    probe = frames[0]

    def predicting():  # the robot's predicting thread, never paused
        while not stop.is_set():
            preds.append(learner.predictor(probe.image, probe.points, probe.calib).prob)

    th = threading.Thread(target=predicting)
    th.start()
    learner.start()  # the background worker labels and trains while frames arrive
    traj = B[0].trajectory
    for k in range(len(traj.times)):
        learner.push_pose(traj.times[k], traj.poses[k])
        j = int(np.searchsorted(B[0].timestamps, traj.times[k]))
        if j < len(frames) and abs(B[0].timestamps[j] - traj.times[k]) < 1e-6:
            learner.push(frames[j])
    deadline = threading.Event()
    while learner.step_count - start < 8 and not deadline.wait(0.05):
        pass
    mid = learner.save(tmp_path / "mid.ckpt")  # on request, while the worker trains
    learner.stop(save_to=tmp_path / "end.ckpt")
    stop.set()
    th.join()
    assert learner.step_count - start >= 8 and len(published) >= 5 and len(preds) >= 5
    # every prediction is one whole published model's output, bit for bit
    refs = [Predictor(m, learner.predictor.size, device="cpu")(probe.image, probe.points, probe.calib).prob
            for m in published]
    distinct = {r.tobytes() for r in refs}
    assert len(distinct) >= 3
    for p in preds:
        assert p.tobytes() in distinct
    assert {p.tobytes() for p in preds} & (distinct - {refs[0].tobytes()})  # it saw new weights
    steps = [torch.load(str(c), weights_only=True)["global_step"] for c in (mid, tmp_path / "end.ckpt")]
    assert start + 8 <= steps[0] <= steps[1] == learner.step_count


def test_restart_from_the_saved_checkpoint_continues(worlds, other_world, tmp_path):
    _, _, B = worlds
    a = OnlineLearner.from_checkpoint(other_world, footprint_labeler(), **KW)
    drive(a, B[0], 1)
    assert a.step_count > 0
    path = a.save(tmp_path / "adapted.ckpt")
    b = OnlineLearner.from_checkpoint(path, footprint_labeler(), **KW)
    assert b.step_count == a.step_count and b.stats["frames_labelled"] == a.stats["frames_labelled"]
    sa, sb = a.module.model.state_dict(), b.module.model.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    # the checkpoint is a train-stage checkpoint: the deploy loader and Lightning read it
    net = load_network(path)
    assert all(torch.equal(sa[k], v) for k, v in net.model.state_dict().items())
    from trav.models.module import TravLightningModule

    TravLightningModule.load_from_checkpoint(str(path), map_location="cpu")
    # the same step on the same batch moves both to the same weights (optimiser state restored)
    item = a.replay.items[0]
    torch.manual_seed(0)
    la = a.train_on([item])
    torch.manual_seed(0)
    lb = b.train_on([item])
    assert la == lb and a.step_count == b.step_count
    sa, sb = a.module.model.state_dict(), b.module.model.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)


def test_adapt_stage_reports_frozen_adapting_and_offline_over_driven_time(worlds, other_world, tmp_path):
    """stages=[adapt] on world B from world A's network, simulated clock: the curves, the
    metrics, the figure and the adapted checkpoint; a second run gives the same numbers."""
    from tests.test_run import compose_cfg
    from trav.run import run

    tmp = worlds[0]
    args = ["stages=[adapt]", "dataset=folder", f"dataset.root={tmp / 'B'}", "labeler=ours",
            f"dataset.footprint.n_future={N_FUTURE}", "features.device=cpu", "~logger",
            f"adapt.checkpoint={other_world}", f"adapt.offline_checkpoint={other_world}",
            "adapt.report_at_s=[2,5,60]", "adapt.window_s=2", "adapt.eval_every_s=1",
            "adapt.steps_per_s=8", "adapt.lr=1e-3", "adapt.publish_every=2", "adapt.held_out_frames=4"]
    m = run(compose_cfg(args), tmp_path / "run")
    assert m["adapt/seconds_driven"] == pytest.approx(5.5) and m["adapt/frames"] == 12
    assert m["adapt/frames_labelled"] == 12 and m["adapt/steps"] > 20 and m["adapt/start_step"] == 28  # A's steps
    assert "adapt/iou@60s" not in m  # the drive is shorter
    assert m["adapt/iou@5s"] > m["adapt/frozen_iou@5s"] + 0.3
    assert m["adapt/held_out_iou@5s"] > m["adapt/frozen_held_out_iou"] + 0.3
    assert m["adapt/offline_held_out_iou"] == m["adapt/frozen_held_out_iou"]  # the same network here
    assert "adapt/gap_closed" not in m  # undefined without a ceiling above the start
    assert (tmp_path / "run" / "figures" / "adapt_iou.png").stat().st_size > 0
    curve = json.loads((tmp_path / "run" / "adapt_curve.json").read_text())
    assert len(curve["held_out"]["curve"]) >= 6 and set(curve["live"]) == {"frozen", "adapting", "offline"}
    adapted = Predictor.from_checkpoint(tmp_path / "run" / "checkpoints" / "adapted.ckpt", device="cpu")
    assert iou_at(adapted, B_held_out(worlds))[0] > 0.5
    again = run(compose_cfg(args), tmp_path / "again")  # the simulated clock: the machine's speed does not matter
    assert {k: v for k, v in again.items() if k.startswith("adapt/")} == {k: v for k, v in m.items() if k.startswith("adapt/")}


def B_held_out(worlds):
    return worlds[2][1]


def test_adapt_stage_in_real_time_runs_the_worker_within_its_budget(worlds, other_world, tmp_path):
    from tests.test_run import compose_cfg
    from trav.run import run

    tmp = worlds[0]
    m = run(compose_cfg(["stages=[adapt]", "dataset=folder", f"dataset.root={tmp / 'B'}", "labeler=footprint",
                         f"dataset.footprint.n_future={N_FUTURE}", "~logger", f"adapt.checkpoint={other_world}",
                         "adapt.realtime=true", "adapt.report_at_s=[5]", "adapt.held_out_frames=2",
                         "adapt.steps_per_s=4", "adapt.figure=false", "adapt.threshold=0.3"]), tmp_path / "rt")
    assert m["adapt/threshold"] == 0.3  # adapt.threshold decides for the networks scored
    assert m["adapt/wall_seconds"] >= 5.0  # the 5.5 s drive took its own time
    assert m["adapt/frames_labelled"] == 12 and 0 < m["adapt/steps"] <= m["adapt/steps_budget"] == 22
    assert m["adapt/label_lag_s"] >= 1.0  # a frame waits for its 3 s look-ahead (the last ones less)


def test_a_skipped_frame_is_counted_and_never_trains(worlds, other_world):
    from trav.labelers.base import SkipFrame

    class Stopped:  # a robot that never moves: no frame has a future footprint
        footprint, horizon_s = Footprint(1.0, 0.5, N_FUTURE), None

        def label(self, seq, frame):
            raise SkipFrame("no future motion")

    learner = OnlineLearner.from_checkpoint(other_world, Stopped(), **KW)
    before = {k: v.clone() for k, v in learner.module.model.state_dict().items()}
    drive(learner, worlds[2][0], 4)
    assert learner.stats["skipped/no future motion"] == 12 and len(learner.replay) == 0
    assert all(torch.equal(before[k], v) for k, v in learner.module.model.state_dict().items())
    assert learner.summary()["ring"] == 0  # skipped frames leave the ring


def test_label_train_adapt_uses_the_run_trained_network_as_the_ceiling(worlds, other_world, tmp_path):
    """stages=[label,train,adapt]: the offline network trained in the same run on this world's
    own labels is the third curve and the ceiling of adapt/gap_closed."""
    from tests.test_run import compose_cfg
    from trav.run import run

    tmp = worlds[0]
    m = run(compose_cfg(["stages=[label,train,adapt]", "dataset=folder", f"dataset.root={tmp / 'B'}",
                         "labeler=footprint", f"dataset.footprint.n_future={N_FUTURE}", "~logger",
                         f"paths.labels_dir={tmp_path / 'labels'}", "label.figures=0",
                         "train.image_size=[96,64]", "train.pretrain_lidar.enabled=false", "trainer.max_epochs=1",
                         f"adapt.checkpoint={other_world}", "adapt.report_at_s=[5]", "adapt.held_out_frames=2",
                         "adapt.steps_per_s=2", "adapt.figure=false"]), tmp_path / "run")
    assert m["label/frames_labelled"] == 12 and m["train/frames"] == 12
    assert "adapt/offline_held_out_iou" in m and "adapt/offline_iou@5s" in m
    if m["adapt/offline_held_out_iou"] > m["adapt/frozen_held_out_iou"] + 1e-6:
        closed = (m["adapt/held_out_iou"] - m["adapt/frozen_held_out_iou"]) / \
                 (m["adapt/offline_held_out_iou"] - m["adapt/frozen_held_out_iou"])
        assert m["adapt/gap_closed"] == pytest.approx(closed)


def test_the_handover_check_catches_an_in_place_update(worlds, other_world):
    """The control of the atomic hand-over test: weights copied into the predictor's model in
    place, while it predicts, give predictions that are no whole model's output."""
    import copy
    import time

    frame = worlds[2][0][0]
    predictor = Predictor.from_checkpoint(other_world, device="cpu")
    versions = [copy.deepcopy(predictor.model)]
    for k in range(2):  # two other weight sets
        m = copy.deepcopy(versions[0])
        with torch.no_grad():
            for p in m.parameters():
                p.add_(0.05 * (k + 1))
        versions.append(m)
    refs = {Predictor(m, predictor.size, device="cpu")(frame.image, frame.points, frame.calib).prob.tobytes()
            for m in versions}
    preds, stop = [], threading.Event()

    def predicting():
        while not stop.is_set():
            preds.append(predictor(frame.image, frame.points, frame.calib).prob.tobytes())

    th = threading.Thread(target=predicting)
    th.start()
    with torch.no_grad():
        for m in versions[1:]:  # the wrong way: parameter by parameter into the live model
            for dst, src in zip(predictor.model.parameters(), m.parameters(), strict=True):
                dst.copy_(src)
                time.sleep(0.002)
    stop.set()
    th.join()
    assert any(p not in refs for p in preds)  # half-updated models were seen
