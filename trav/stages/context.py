"""What every stage receives: the config, the output folder and the built dataset."""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from trav.datasets.base import Dataset
from trav.registry import DATASETS

# keys of the dataset config node that describe the robot and its per-dataset labeling
# parameters (the paper sets c_step, c_slope, w_g, K per dataset), not the adapter
ROBOT_KEYS = ("footprint", "labeling", "labeling_by_kind")


def build_dataset(dataset_cfg: DictConfig | dict) -> Dataset:
    """Build the registered dataset adapter from ``cfg.dataset`` (robot keys stripped)."""
    node = OmegaConf.to_container(dataset_cfg, resolve=True) if isinstance(dataset_cfg, DictConfig) else dict(dataset_cfg)
    for k in ROBOT_KEYS:
        node.pop(k, None)
    return DATASETS.build(node)


@dataclass
class Footprint:
    """The robot's footprint parameters (paper Sec. III-A-1)."""

    sensor_height: float  # h (m)
    radius: float  # r (m)
    n_future: int  # n future trajectory poses
    horizon_s: float | None = None  # optional cap on the look-ahead in seconds

    def height_for(self, calib) -> float:
        """h for a sequence: the LiDAR's height in the calibration's base frame
        (``T_base_lidar``, origin on the ground) wins, then the calibration's measured
        ``lidar_height``, then the config."""
        if calib.T_base_lidar is not None:
            return float(calib.T_base_lidar[2, 3])
        return float(calib.lidar_height) if calib.lidar_height is not None else self.sensor_height


@dataclass
class RunContext:
    cfg: DictConfig
    out_dir: Path
    metrics: dict[str, float] = field(default_factory=dict)
    state: dict = field(default_factory=dict)  # what one stage hands the next (a trained module)

    @cached_property
    def dataset(self) -> Dataset:
        return build_dataset(self.cfg.dataset)

    @property
    def fast_dev_run(self) -> int:
        """Batches per stage in a smoke run (``trainer.fast_dev_run=true`` -> 1, ``=N`` -> N),
        0 in a real run. :func:`trav.run.run` marks such a run's metrics ``run/fast_dev_run``."""
        trainer = self.cfg.get("trainer") or {}
        value = trainer.get("fast_dev_run", False)
        if isinstance(value, bool) or value is None:
            return int(bool(value))
        return max(0, int(value))

    def limit(self, items: Iterable, per_batch: int = 1) -> Iterable:
        """``items`` as they are in a real run; in a ``trainer.fast_dev_run`` smoke run, only
        the first ``fast_dev_run`` batches of them (``per_batch`` items per batch).

        Every stage calls it on its main loop, so a smoke run touches each stage once in
        seconds: ``for batch in ctx.limit(loader)`` (a DataLoader: one item is one batch) or
        ``frames = ctx.limit(frames, per_batch=batch_size)`` (a list of frames). A list stays
        a list; any other iterable becomes a lazy slice of it.
        """
        n = self.fast_dev_run
        if not n:
            return items
        if isinstance(items, list):
            return items[: n * per_batch]
        return itertools.islice(items, n * per_batch)

    @property
    def figures_dir(self) -> Path:
        d = self.out_dir / "figures"
        d.mkdir(parents=True, exist_ok=True)
        return d

    def footprint(self, calib_height: float | None = None) -> Footprint:
        fp = self.cfg.dataset.get("footprint") or {}
        h = calib_height if calib_height is not None else fp.get("sensor_height", 1.0)
        horizon = fp.get("horizon_s")
        return Footprint(float(h), float(fp.get("radius", 0.5)), int(fp.get("n_future", 100)),
                         None if horizon is None else float(horizon))
