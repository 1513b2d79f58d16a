"""The live node: camera + LiDAR + odometry in, traversability and a rolling map out.

    python -m trav.ros.node --ros-args -p checkpoint:=last.ckpt -p calib:=drive/calib.yaml

A thin shell (docs/ros2.md): the subscriber callbacks only store the newest messages
(:class:`~trav.ros.pairing.PairQueue`, :class:`~trav.ros.pairing.OdomBuffer`); one worker
thread takes the newest image-scan pair, runs the same :class:`~trav.deploy.predictor.Predictor`
and :class:`~trav.deploy.mapping.TraversabilityMap` the ``predict`` / ``map`` stages use, and
publishes (all under the node's namespace, ``~/``):

* ``traversability``: ``sensor_msgs/Image`` 32FC1, probability per pixel, the camera's header;
* ``overlay``: ``sensor_msgs/Image`` rgb8, traversable pixels tinted (RViz, Foxglove);
* ``points``: ``sensor_msgs/PointCloud2`` x, y, z, intensity, traversability (NaN: unseen),
  the scan's header, its no-returns removed;
* ``map``: ``nav_msgs/OccupancyGrid`` in the odom frame, robot-centred and rolling, graded
  ``round(100 (1 - fused))``, -1 unknown (reliable, transient local);
* ``elevation``: ``sensor_msgs/PointCloud2`` of the observed cell centres, x, y, z = elevation,
  traversability (fused), variance, in the odom frame (reliable, transient local);
* ``diagnostics``: ``diagnostic_msgs/DiagnosticArray``: frames, dropped, ms per step, ...

The map is only updated from a pose interpolated at the scan's stamp; a scan without one
updates nothing (warned about, counted).

``adapt:=true`` (:mod:`trav.ros.adapt`): each frame fused into the map also goes, with its
pose and the odometry, to an :class:`~trav.deploy.online.OnlineLearner` that starts from the
checkpoint, labels and trains on its own thread and hands this node's predictor new weights;
on shutdown the adapted checkpoint is written to ``adapt_save``.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback

import numpy as np

from trav.errors import TravError, one_line
from trav.ros import params as P
from trav.ros.pairing import OdomBuffer, PairQueue
from trav.tools.bag_messages import stamp_to_sec

try:
    import rclpy
    from rclpy.node import Node
except ImportError:  # pragma: no cover - the ros extra is not installed
    sys.exit("trav: error: trav.ros needs rclpy: pip install -e '.[ros]' (or source a ROS 2 install)")

from trav.data import Frame  # noqa: E402
from trav.deploy.costmap import occupancy_values  # noqa: E402
from trav.ros import convert as C  # noqa: E402
from trav.ros.diagnostics import Stats, Warner, diagnostics_msg  # noqa: E402
from trav.tools.bag_messages import BagImportError  # noqa: E402
from trav.viz import overlay_gt  # noqa: E402


class TravNode(Node):
    """The node (see the module docstring). Raises :class:`~trav.errors.TravError`,
    ``FileNotFoundError`` or ``ValueError`` with a one-line message for a bad parameter,
    calibration or checkpoint."""

    def __init__(self, **overrides):
        super().__init__("trav")
        from rcl_interfaces.msg import ParameterDescriptor

        desc, self.values = P.descriptions(), {}
        for name, default in P.defaults().items():
            value = overrides.get(name, None if default == [] else default)
            got = self.declare_parameter(name, value, ParameterDescriptor(description=desc[name], dynamic_typing=True)).value
            self.values[name] = P.coerce(name, got, default)
        v = self.values
        self.warn = Warner(self.get_logger(), v["warn_every"])
        self.stats = Stats()
        self._setup_network_and_map(v)
        self._setup_io(v)
        self.running = False
        self.worker = threading.Thread(target=self._work, name="trav-worker", daemon=True)

    # ---- setup --------------------------------------------------------------------------------
    def _setup_network_and_map(self, v: dict) -> None:
        from trav.threads import apply_threads, resolve_threads

        apply_threads(resolve_threads(v["threads"]))  # before torch is imported
        if not v["checkpoint"]:
            raise TravError("parameter checkpoint: not set; pass --ros-args -p checkpoint:=PATH "
                            "(the last.ckpt that stages=[train] writes)")
        from pathlib import Path

        if not Path(v["checkpoint"]).is_file():  # before torch loads: a typo fails at once
            raise TravError(f"{v['checkpoint']}: checkpoint not found (parameter checkpoint); pass the "
                            "last.ckpt that stages=[train] writes, e.g. outputs/<date>/<time>/checkpoints/last.ckpt")
        T_base = P.matrix("T_base_lidar", v["T_base_lidar"])
        if v["calib"] or not v["camera_info_topic"]:
            self.calib = P.load_calib(v)
            T_base = self.calib.T_base_lidar
        else:
            self.calib = None  # from the first CameraInfo
        # T_odom_lidar = T_odom_base @ T_base_lidar; without T_base_lidar the odometry is the LiDAR's pose
        self.T_child_lidar = np.eye(4) if T_base is None else T_base
        from trav.deploy.mapping import TraversabilityMap
        from trav.deploy.predictor import Predictor

        thr = None if v["threshold"] < 0 else v["threshold"]
        self.adapt = None
        if v["adapt"]:  # the learner loads the checkpoint and owns the one predictor
            from trav.ros.adapt import NodeLearner

            self.adapt = NodeLearner(v, self.get_logger())
            self.predictor = self.adapt.predictor
        else:
            self.predictor = Predictor.from_checkpoint(v["checkpoint"], device=v["device"], precision=v["precision"],
                                                       threshold=thr)
        self.map = TraversabilityMap(**P.map_kwargs(v))
        if self.calib is not None:  # allocate the predictor's buffers now, not on the first frame
            W, H = self.calib.image_size
            self.predictor(np.zeros((H, W, 3), np.uint8), np.zeros((0, 4), np.float32), self.calib)

    def _setup_io(self, v: dict) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import OccupancyGrid, Odometry
        from rclpy.qos import (
            DurabilityPolicy,
            QoSProfile,
            ReliabilityPolicy,
            qos_profile_sensor_data,
        )
        from sensor_msgs.msg import CameraInfo, CompressedImage, Image, PointCloud2

        out = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub = {"traversability": self.create_publisher(Image, "~/traversability", out),
                    "overlay": self.create_publisher(Image, "~/overlay", out),
                    "points": self.create_publisher(PointCloud2, "~/points", out),
                    "map": self.create_publisher(OccupancyGrid, "~/map", latched),
                    "elevation": self.create_publisher(PointCloud2, "~/elevation", latched),
                    "diagnostics": self.create_publisher(DiagnosticArray, "~/diagnostics", out)}
        if v["image_type"] not in ("raw", "compressed"):
            raise TravError(f"parameter image_type: {v['image_type']!r} is neither raw nor compressed")
        self.topics = {"image": v["image_topic"], "scan": v["cloud_topic"], "odom": v["odom_topic"]}
        self.pairs = PairQueue(v["pair_tolerance"], v["queue"])
        self.odom = OdomBuffer(v["odom_history"], jump=v["time_jump"])
        img_type = Image if v["image_type"] == "raw" else CompressedImage
        sd = qos_profile_sensor_data
        self.create_subscription(img_type, v["image_topic"], lambda m: self._on_sensor("image", m), sd)
        self.create_subscription(PointCloud2, v["cloud_topic"], lambda m: self._on_sensor("scan", m), sd)
        self.create_subscription(Odometry, v["odom_topic"], self._on_odom, sd)
        if self.calib is None:
            self.create_subscription(CameraInfo, v["camera_info_topic"], self._on_camera_info, sd)
        self.get_logger().info(
            f"ready: {v['image_topic']} ({v['image_type']}) + {v['cloud_topic']} + {v['odom_topic']} -> "
            f"{self.get_fully_qualified_name()}/{{traversability,overlay,points,map,elevation,diagnostics}}")
        if self.adapt is not None:
            lr = self.adapt.learner
            self.get_logger().info(
                f"adapt: learning while driving from step {lr.step_count}, labeler {v['adapt_labeler']} "
                f"(look-ahead {lr.n_future} poses" + (f" or {lr.horizon_s:g} s" if lr.horizon_s is not None else "")
                + f"), {lr.steps_per_s:g} steps per s of drive, replay {lr.replay.capacity}; adapted checkpoint -> "
                + (v["adapt_save"] or "not saved (adapt_save empty)"))

    # ---- callbacks: store only ------------------------------------------------------------------
    def _on_sensor(self, key: str, msg) -> None:
        self.pairs.add(key, stamp_to_sec(msg.header.stamp), msg)

    def _on_odom(self, msg) -> None:
        v = self.values
        frames = (msg.header.frame_id.lstrip("/"), msg.child_frame_id.lstrip("/"))
        if frames != (v["odom_frame"].lstrip("/"), v["base_frame"].lstrip("/")):
            self.warn(v["odom_topic"], "frames", f"{v['odom_topic']}: odometry is {frames[0]} -> {frames[1]} but the parameters say "
                      f"odom_frame={v['odom_frame']}, base_frame={v['base_frame']}; its pose is used as it is")
        try:
            T = C.odometry_pose(msg)
        except BagImportError as e:
            return self.warn(v["odom_topic"], "pose", f"{v['odom_topic']}: {e}; message ignored")
        self.odom.add(stamp_to_sec(msg.header.stamp), T @ self.T_child_lidar)

    def _on_camera_info(self, msg) -> None:
        if self.calib is None:
            try:
                self.calib = P.load_calib(self.values, msg)
                self.get_logger().info(f"calibration from {self.values['camera_info_topic']}: {self.calib.image_size}")
            except (TravError, ValueError) as e:
                self.warn(self.values["camera_info_topic"], "camera_info",
                          f"{self.values['camera_info_topic']}: {one_line(str(e))}")

    # ---- the worker -----------------------------------------------------------------------------
    def start(self) -> None:
        self.running = True
        if self.adapt is not None:
            self.adapt.start()
        self.worker.start()

    def stop(self) -> None:
        """Stop the worker (the learner goes on until :meth:`close_adapt`)."""
        self.running = False
        if self.worker.is_alive():
            self.worker.join(timeout=10.0)

    def close_adapt(self) -> str | None:
        """With adapt: stop the learner, save to ``adapt_save`` if set; the line to log."""
        return None if self.adapt is None else self.adapt.close()

    def _work(self) -> None:
        """Newest pair -> traversability published at once; its map update runs next, unless a
        newer pair is already waiting: then that pair's traversability goes out first (the
        map updates stay in stamp order, at most one waits)."""
        job = None
        while self.running and rclpy.ok():
            pair, problems = self.pairs.take()
            for p in problems:
                other = "scan" if p.key == "image" else "image"
                self.warn(self.topics[p.key], "stamp", f"{self.topics[p.key]}: stamp {p.stamp:.3f} s has no "
                          f"{self.topics[other]} message within pair_tolerance={self.pairs.tolerance:g} s "
                          f"(nearest {p.nearest:.3f} s away); skipped")
            try:
                if pair is not None:
                    new = self._predict(*pair)
                    if job is not None:
                        self._update_map(job, block=True)
                    job = new
                elif job is not None:
                    job = None if self._update_map(job, block=False) else job
                else:
                    self.pairs.wait(0.05)
                self._housekeeping()
            except Exception as e:
                if not (self.running and rclpy.ok()):
                    return  # publishing after shutdown: the context is gone
                # a bug, not bad input: say so with the traceback, and keep the robot's node up
                job = None
                self.stats.skipped += 1
                self.get_logger().error(f"processing a pair failed ({type(e).__name__}: {e}); skipped\n"
                                        + traceback.format_exc(), throttle_duration_sec=self.values["warn_every"])

    def _predict(self, img, scan) -> dict | None:
        """Decode, predict, publish the per-frame outputs; returns the map update to do (or
        None when the pair was skipped)."""
        t0 = time.perf_counter()
        v, calib = self.values, self.calib
        if calib is None:
            self.stats.skipped += 1
            return self.warn(v["camera_info_topic"], "camera_info",
                             f"{v['camera_info_topic']}: no CameraInfo received yet; pair skipped")
        try:
            rgb = C.decode_image(img.msg, self.topics["image"])
            pts = C.decode_cloud(scan.msg, self.topics["scan"])
        except BagImportError as e:  # its message starts with the topic
            self.stats.skipped += 1
            return self.warn(str(e).split(":", 1)[0], "decode", f"{e}; pair skipped")
        if rgb.shape[1::-1] != tuple(calib.image_size):
            self.stats.skipped += 1
            return self.warn(self.topics["image"], "size", f"{self.topics['image']}: image is {rgb.shape[1]}x"
                             f"{rgb.shape[0]} but the calibration says {list(calib.image_size)}; pair skipped")
        pred = self.predictor(rgb, pts, calib)
        if self.adapt is not None:
            self.adapt.last_weights = pred.weights
        hdr = img.msg.header
        self.pub["traversability"].publish(C.prob_image(pred.prob, hdr))
        self.stats.published(img.stamp, time.perf_counter() - t0, time.monotonic() - max(img.arrival, scan.arrival))
        if v["publish_overlay"] and self._wanted("overlay"):
            tinted = overlay_gt(rgb, pred.mask.astype(np.uint8))  # the predict stage's overlay
            self.pub["overlay"].publish(C.rgb_image(tinted, hdr))
        if v["publish_points"] and self._wanted("points"):
            cols = {"x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2], "intensity": pts[:, 3], "traversability": pred.point_prob}
            self.pub["points"].publish(C.cloud(cols, scan.msg.header))
        return {"rgb": rgb, "points": pts, "pred": pred, "t": scan.stamp, "stamp": scan.msg.header.stamp,
                "deadline": time.monotonic() + v["odom_timeout"]}

    def _update_map(self, job: dict, block: bool) -> bool:
        """Fuse a processed scan into the map at its interpolated pose. ``block``: wait for
        odometry up to the job's deadline; else wait a moment only. Returns False while the
        odometry may still reach the scan's stamp (the job stays pending), True when done:
        updated, or given up without a pose (warned; the map keeps its last pose-true state)."""
        v = self.values
        left = max(0.0, job["deadline"] - time.monotonic())
        pose, status = self.odom.wait_pose(job["t"], left if block else min(left, 0.02))
        if pose is None and status == "later" and not block and time.monotonic() < job["deadline"]:
            return False
        if pose is None:
            self.stats.no_pose += 1
            why = ("it is past the newest odometry after odom_timeout" if status == "later"
                   else "it is before the odometry kept (odom_history)")
            self.warn(v["odom_topic"], "no_pose", f"{v['odom_topic']}: no pose at the scan's stamp {job['t']:.3f} s "
                      f"({why}); the map is not updated from this scan")
            return True
        frame = Frame(image=job["rgb"], points=job["points"], calib=self.calib, pose=pose, timestamp=job["t"],
                      sequence="live", index=self.stats.map_updates, frame_id=str(self.stats.map_updates))
        t0 = time.perf_counter()
        self.map.update(frame, job["pred"])
        self.stats.map_s.append(time.perf_counter() - t0)
        self.stats.map_updates += 1
        self._map_stamp, self._map_dirty = job["stamp"], True
        if self.adapt is not None:  # after the map: the learner only queues it
            self.adapt.feed(job["rgb"], job["points"], self.calib, pose, job["t"], self.odom)
        return True

    def _housekeeping(self) -> None:
        now, v = time.monotonic(), self.values
        if self.adapt is not None:  # the look-ahead of the frames waiting in the learner
            self.adapt.poses(self.odom, waiting_only=True)
        since = now - getattr(self, "_map_t", 0.0)
        period = 1.0 / v["map_rate"] if v["map_rate"] > 0 else 0.0
        # a map is due; it waits while an image is queued (that image's traversability goes out
        # first), but not past a second period (a node that is always behind still maps)
        due = since >= period and (len(self.pairs) == 0 or since >= 2 * period)
        if getattr(self, "_map_dirty", False) and due and (self._wanted("map") or self._wanted("elevation")):
            self._publish_map()
            self._map_t, self._map_dirty = now, False
        if v["diagnostics_rate"] > 0 and now - getattr(self, "_diag_t", 0.0) >= 1.0 / v["diagnostics_rate"]:
            self.pub["diagnostics"].publish(diagnostics_msg(self, self.get_clock().now().to_msg()))
            self._diag_t = now

    def _wanted(self, name: str) -> bool:
        """Whether anyone subscribes to output ``name`` (an output nobody reads costs nothing:
        the overlay, the points and the map messages are built only then)."""
        return self.pub[name].get_subscription_count() > 0

    def _publish_map(self) -> None:
        t0 = time.perf_counter()
        L = self.map.layers()  # computes the geometric layer (scans since the last map only fused)
        hdr = C.header(self._map_stamp, self.values["odom_frame"])
        self.pub["map"].publish(C.occupancy_grid(occupancy_values(L["trav"]), L["origin"], self.map.resolution, hdr))
        seen = L["observed_count"] > 0
        xs, ys = self.map.cell_centres()
        cols = {"x": xs[seen], "y": ys[seen], "z": L["elevation"][seen], "traversability": L["trav"][seen],
                "variance": L["variance"][seen]}
        self.pub["elevation"].publish(C.cloud(cols, hdr))
        self.stats.maps += 1
        self.stats.map_pub_s.append(time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    """``python -m trav.ros.node [--ros-args ...]``: 0 after SIGINT, 1 with a one-line
    ``trav: error: ...`` for a bad parameter, calibration or checkpoint."""
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from trav.ros.fastdds import apply_profile

    try:
        profile = apply_profile()  # before rclpy.init creates the participant
    except TravError as e:
        print(f"trav: error: {one_line(str(e))}", file=sys.stderr)
        return 1
    rclpy.init(args=sys.argv if argv is None else argv)
    try:
        node = TravNode()
    except (TravError, FileNotFoundError, ValueError) as e:
        print(f"trav: error: {one_line(str(e))}", file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    node.get_logger().info(profile)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    node.start()
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.stop()
        status = 0
        try:
            line = node.close_adapt()
        except (OSError, RuntimeError) as e:  # adapt_save not writable (torch.save: RuntimeError): say so
            line, status = f"trav: error: parameter adapt_save: {one_line(str(e))}", 1
        s = node.stats
        q = node.pairs
        print(f"trav.ros.node: shut down after {s.frames} frames ({q.dropped} dropped, "
              f"{q.unpaired} unpaired ({q.unpaired_by['image']} images, {q.unpaired_by['scan']} scans), "
              f"{s.skipped} skipped, {s.map_updates} map updates; received {q.received['image']} images, "
              f"{q.received['scan']} scans)", file=sys.stderr)
        if line:
            print(line if line.startswith("trav: error") else f"trav.ros.node: {line}", file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
