"""The node's ROS parameters: names, descriptions and defaults, the defaults read from
``conf/config.yaml`` (``predict``: device, precision, threshold; ``map.grid``: the map;
``ros``: topics, frames, timing), so no number is written twice. No rclpy here: the node
declares :data:`PARAMS` and hands the values to :func:`load_calib` / :func:`map_kwargs`.

A parameter holds one value per name; ROS parameters cannot be ``null``, so an unset path is
``""`` and ``threshold < 0`` means "the checkpoint's own" (the best-F1 threshold its eval stage
stored, else 0.5). Matrices are 16 floats, row-major.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache
from pathlib import Path

import numpy as np

from trav.errors import ConfigError, DataError

CONF = Path(__file__).resolve().parents[2] / "conf" / "config.yaml"

#: name -> description; the defaults come from :func:`defaults`
PARAMS: dict[str, str] = {
    "checkpoint": "trav checkpoint (last.ckpt of stages=[train]); required",
    "calib": "trav calib.yaml (K, T_cam_lidar, image_size; T_base_lidar); empty: camera_info_topic + T_cam_lidar",
    "T_cam_lidar": "16 floats, row-major LiDAR -> camera optical frame (only with calib empty)",
    "T_base_lidar": "16 floats, row-major LiDAR -> robot base (odometry child frame); overrides calib.yaml's; empty: calib's",
    "device": "torch device: auto | cpu | cuda | cuda:1 (conf predict.device)",
    "precision": "32 | 16-mixed | bf16-mixed (conf predict.precision)",
    "threads": "torch CPU threads: auto (OMP_NUM_THREADS, else the cores) or a number (conf threads)",
    "threshold": "traversable at probability >= this (overlay); < 0: the checkpoint's best-F1 threshold, else 0.5",
    "image_topic": "sensor_msgs/Image or CompressedImage input (see image_type)",
    "image_type": "raw (sensor_msgs/Image) | compressed (sensor_msgs/CompressedImage)",
    "cloud_topic": "sensor_msgs/PointCloud2 input (LiDAR frame)",
    "odom_topic": "nav_msgs/Odometry input: the pose, interpolated at each scan's stamp",
    "camera_info_topic": "sensor_msgs/CameraInfo: intrinsics when calib is empty",
    "odom_frame": "frame id of ~/map and ~/elevation (the odometry's header.frame_id)",
    "base_frame": "the odometry's child_frame_id (a mismatch is warned about)",
    "pair_tolerance": "s: the largest image-scan stamp difference of a pair",
    "odom_timeout": "s (wall): how long a scan waits for odometry to reach its stamp",
    "odom_history": "s of odometry kept for interpolation",
    "time_jump": "s: an odometry stamp this far behind the newest restarts the odometry buffer (a replayed bag)",
    "queue": "newest messages kept per input; older unprocessed images are dropped and counted",
    "map_rate": "Hz: ~/map and ~/elevation at most this often (0: after every update)",
    "diagnostics_rate": "Hz of ~/diagnostics",
    "warn_every": "s between two warnings of one topic and problem",
    "publish_overlay": "publish ~/overlay (rgb8)",
    "publish_points": "publish ~/points (PointCloud2 with a traversability field)",
    "adapt": "learn while driving: label the processed frames, train the network off the worker thread, "
             "hand the predictor new weights (docs/ros2.md)",
    "adapt_labeler": "with adapt: the labeler, conf/labeler/<name> (footprint | ours | ...)",
    "adapt_overrides": "with adapt: space-separated Hydra overrides for the labeler and its backends "
                       "(labeler.horizon_s=2 dataset.footprint.radius=0.4 segmenter=opencv ...)",
    "adapt_save": "with adapt: write the adapted checkpoint here on shutdown; empty: not saved",
}

#: the OnlineLearner arguments the node takes from conf/config.yaml ``adapt:`` as ``adapt_<key>``
#: (ROS parameters cannot be null: ``labels_per_s`` 0, ``horizon_s`` < 0, ``n_future`` 0 mean "unset")
LEARNER: dict[str, str] = {
    "ring": "frames kept waiting for their look-ahead (must span the labeler's horizon)",
    "replay": "labelled frames kept for training",
    "policy": "replay eviction: fifo | reservoir",
    "batch_size": "replay items per gradient step",
    "lr": "AdamW learning rate (constant)",
    "weight_decay": "AdamW weight decay",
    "steps_per_s": "gradient steps per second of drive (the compute budget)",
    "labels_per_s": "labels per second of drive; 0: every frame once its look-ahead arrived",
    "max_backlog_s": "s of drive: budget left unspent longer is dropped (a slow machine lags, work does not pile up)",
    "publish_every": "gradient steps between two weight hand-overs to the predictor",
    "horizon_s": "s: look-ahead a frame waits for; < 0: the labeler's",
    "n_future": "poses of look-ahead; 0: the labeler's footprint n_future",
}
UNSET = {"labels_per_s": 0.0, "horizon_s": -1.0, "n_future": 0}


@lru_cache(maxsize=1)
def _conf() -> dict:
    """``threads`` and the ``predict``, ``map.grid``, ``ros``, ``adapt`` and ``train`` sections of ``conf/config.yaml``, resolved
    (the grid's ``${oc.select:dataset...}`` fall back to the defaults written next to them)."""
    from omegaconf import OmegaConf

    if not CONF.is_file():
        raise ConfigError(f"{CONF}: trav's config not found; install trav from a clone with 'pip install -e .[ros]'")
    cfg = OmegaConf.load(CONF)
    out = {k: OmegaConf.to_container(OmegaConf.select(cfg, k), resolve=True)
           for k in ("predict", "map", "ros", "adapt", "train")}
    return {**out, "threads": cfg.threads}


def grid_defaults() -> dict:
    """``conf/config.yaml`` ``map.grid``: TraversabilityMap's keyword arguments."""
    return dict(_conf()["map"]["grid"])


def defaults() -> dict:
    """Every parameter's default: :data:`PARAMS` plus ``map.<key>`` for each ``map.grid`` key."""
    c = _conf()
    p, r = c["predict"], c["ros"]
    out = {"checkpoint": p["checkpoint"] or "", "calib": "", "T_cam_lidar": [], "T_base_lidar": [],
           "device": str(p["device"]), "precision": str(p["precision"]), "threads": str(c["threads"]),
           "threshold": -1.0 if p["threshold"] is None else float(p["threshold"])}
    out.update({k: v for k, v in r.items() if k != "player"})
    out.update({f"map.{k}": v for k, v in grid_defaults().items()})
    a = c["adapt"]
    out.update({f"adapt_{k}": UNSET[k] if a[k] is None else a[k] for k in LEARNER})
    return out


def descriptions() -> dict[str, str]:
    d = dict(PARAMS)
    d.update({f"map.{k}": f"TraversabilityMap {k} (conf/config.yaml map.grid.{k})" for k in grid_defaults()})
    d.update({f"adapt_{k}": f"with adapt: {text} (conf/config.yaml adapt.{k})" for k, text in LEARNER.items()})
    return d


def learner_kwargs(values: dict) -> dict:
    """OnlineLearner's keyword arguments from the ``adapt_*`` parameters (the unset values
    back to ``None``) and ``train.sparse_dilation``; odometry makes the trajectory."""
    kw = {k: values[f"adapt_{k}"] for k in LEARNER}
    if kw["labels_per_s"] <= 0:
        kw["labels_per_s"] = None
    if kw["horizon_s"] < 0:
        kw["horizon_s"] = None
    if kw["n_future"] <= 0:
        kw["n_future"] = None
    if kw["policy"] not in ("fifo", "reservoir"):
        raise ConfigError(f"parameter adapt_policy: {kw['policy']!r} is neither fifo nor reservoir")
    for k in ("ring", "replay", "batch_size", "publish_every"):
        if kw[k] < 1:
            raise ConfigError(f"parameter adapt_{k}: {kw[k]} must be >= 1")
    return {**kw, "frame_poses": False, "sparse_dilation": int(_conf()["train"]["sparse_dilation"])}


def build_labeler(values: dict):
    """The labeler ``adapt_labeler`` with ``adapt_overrides``, composed from ``conf/`` as a run
    composes it (its segmenter, features and the robot's ``dataset.footprint``), so the
    node's labels are the ``label`` stage's. Raises :class:`ConfigError` (one line)."""
    import shlex

    from hydra.errors import HydraException

    from trav.run import compose_config
    from trav.stages.context import RunContext
    from trav.stages.label import build_labeler as build

    name = values["adapt_labeler"]
    options = sorted(p.stem for p in (CONF.parent / "labeler").glob("*.yaml"))
    if name not in options:
        raise ConfigError(f"parameter adapt_labeler: {name!r} is no labeler; available: {', '.join(options)} (conf/labeler/)")
    try:
        overrides = shlex.split(values["adapt_overrides"])
    except ValueError as e:
        raise ConfigError(f"parameter adapt_overrides: {e}") from None
    try:
        cfg = compose_config([f"labeler={name}", *overrides])
    except HydraException as e:
        raise ConfigError(f"parameter adapt_overrides: {' '.join(str(e).split())}") from None
    return build(RunContext(cfg=cfg, out_dir=Path(".")))


def coerce(name: str, value, default):
    """A parameter's value in its default's type (a YAML ``30`` for a float parameter, ints
    for a list of floats); raises ``ConfigError`` naming the parameter."""
    if value is None:
        return default
    try:
        if isinstance(default, bool):
            return bool(value)
        if isinstance(default, float):
            return float(value)
        if isinstance(default, int):
            return int(value)
        if isinstance(default, list):
            return [float(v) for v in value]
        return str(value)
    except (TypeError, ValueError):
        raise ConfigError(f"parameter {name}: {value!r} is not a {type(default).__name__}") from None


def matrix(name: str, values: list[float]) -> np.ndarray | None:
    """16 floats -> (4, 4) float64 rigid transform; unset (empty) -> None."""
    from trav.data import check_rigid

    if not values:
        return None
    if len(values) != 16:
        raise ConfigError(f"parameter {name}: {len(values)} numbers, expected 16 (a row-major 4x4)")
    T = np.asarray(values, np.float64).reshape(4, 4)
    try:
        check_rigid(T, name)
    except ValueError as e:
        raise ConfigError(f"parameter {name}: {e}") from None
    return T


def load_calib(values: dict, camera_info=None):
    """The node's :class:`~trav.data.Calib`: ``calib.yaml`` when ``calib`` is set, else the
    ``CameraInfo`` message ``camera_info`` with ``T_cam_lidar``; ``T_base_lidar`` (when set)
    replaces the file's. Raises :class:`DataError` / :class:`ConfigError` (one line)."""
    from trav.data import Calib

    T_base = matrix("T_base_lidar", values["T_base_lidar"])
    if values["calib"]:
        from trav.datasets.folder import read_calib_yaml

        path = Path(values["calib"])
        if not path.is_file():
            raise DataError(f"{path}: calibration file not found; pass -p calib:=<drive>/calib.yaml "
                            "(trav's folder format) or camera_info_topic with T_cam_lidar")
        calib = read_calib_yaml(path)
    elif camera_info is not None:
        from trav.tools.bag_messages import camera_info_intrinsics

        K, dist, size, model = camera_info_intrinsics(camera_info, values["camera_info_topic"])
        T_cl = matrix("T_cam_lidar", values["T_cam_lidar"])
        if T_cl is None:
            raise ConfigError("parameter T_cam_lidar: not set; with CameraInfo intrinsics the LiDAR -> camera "
                              "extrinsic must be given as 16 floats (or pass calib:=calib.yaml)")
        calib = Calib(K, T_cl, size, dist, None, None, model)
    else:
        raise ConfigError("parameter calib: not set; pass -p calib:=<drive>/calib.yaml (trav's folder "
                          "format) or -p camera_info_topic:=... with -p T_cam_lidar:=[16 floats]")
    return dataclasses.replace(calib, T_base_lidar=T_base) if T_base is not None else calib


def map_kwargs(values: dict) -> dict:
    """TraversabilityMap's keyword arguments from the ``map.*`` parameters and ``device``."""
    kw = {k[4:]: v for k, v in values.items() if k.startswith("map.")}
    dev = str(values["device"])
    if dev == "auto":
        import torch

        dev = "cuda" if torch.cuda.is_available() else "cpu"
    return {**kw, "device": dev}
