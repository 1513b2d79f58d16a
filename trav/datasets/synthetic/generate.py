"""Write a synthetic world to disk in the ``folder`` format (``docs/folder-format.md``).

One world (terrain, objects, route, lighting) per sequence, deterministic from
``(seed, kind, sequence index)``; frames render in a process pool (whole sequences per task,
so each world is built once) and every file is byte-identical for the same parameters.
:func:`ensure_generated` caches the result under ``<root>/<kind>-<hash>/`` (atomic: a temp
folder renamed into place, with a ``COMPLETE`` marker).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import yaml

from trav.data import Calib, Trajectory
from trav.datasets.classes import ClassMap
from trav.datasets.synthetic.drive import camera_extrinsic, intrinsics, trajectory
from trav.datasets.synthetic.scenes import KINDS, build_world
from trav.datasets.synthetic.sensors import render_camera, render_lidar
from trav.datasets.synthetic.textures import CLASS_NAMES, ontology
from trav.datasets.synthetic.traps import lighting_regime
from trav.io import atomic_write_text, write_png, write_point_labels, write_scan

#: Bump whenever the generator's output changes for the same parameters (invalidates caches).
GENERATOR_VERSION = 3  # 3: the LiDAR's blind zone (robot body box, min range as a parameter)

#: ``dataset.lighting`` options (``traps.lighting_regime``).
LIGHTING_MODES = ("default", "shift")

#: Per-kind class -> traversable mapping (the scene's GT semantics; conf mirrors it).
DEFAULT_TRAVERSABLE = {"urban": ["road"], "offroad": ["dirt", "grass", "mud"], "campus": ["path", "sidewalk"]}
DEFAULT_IGNORE = ["sky", "void"]


@dataclass(frozen=True)
class SynthParams:
    """Everything that determines a generated world (hashed into its cache folder name).

    Sizes: ``image_size`` (W, H) px, ``hfov_deg`` camera horizontal field of view;
    ``lidar_beams`` x ``lidar_azimuth_steps`` rays over ``lidar_vfov`` (deg, bottom, top);
    ranges in metres; ``rate`` Hz of the written trajectory; a frame every ``frame_stride``
    trajectory poses; ``future_seconds`` of drive after the last frame (its footprint).
    ``camouflage``: ground-looking obstacles per 100 m of route (``scenes.add_camouflage``);
    0, the default, leaves it out of the hash and ``params.yaml``, so such worlds keep their
    cache folder and bytes from before the option existed. The appearance traps of
    ``dataset=synthetic_hard`` (``traps.py``, ``shadows.py``) follow the same rule:
    ``shadows`` cast shadows, soft over the sun's angular radius ``sun_radius_deg``;
    ``lighting`` ``default`` (random per sequence) or ``shift`` (midday train sequences,
    evening / overcast test sequences); ``tall_grass`` patches per 100 m of route (class
    ``tall_grass``, traversable; the LiDAR sees blades 0.2-0.5 m up).
    The LiDAR's blind zone, on in every world (generator version 3): no return closer than
    ``lidar_min_range`` m, and none through the robot's own body, a box of ``robot_body``
    ``(length, width, height)`` m standing on the ground under the LiDAR (which sits
    ``lidar_height`` above the ground on top of it); ``robot_body=None`` leaves the body out.
    """

    kind: str = "offroad"
    seed: int = 0
    num_sequences: int = 4
    test_sequences: int = 1
    frames_per_sequence: int = 24
    frame_stride: int = 5
    rate: float = 10.0
    future_seconds: float = 12.0
    speed: float = 1.5
    image_size: tuple[int, int] = (320, 192)
    hfov_deg: float = 80.0
    camera_max_range: float = 60.0
    camera_offset: tuple[float, float, float] = (0.15, 0.0, -0.3)
    camera_pitch_deg: float = 10.0
    lidar_beams: int = 32
    lidar_vfov: tuple[float, float] = (-25.0, 15.0)
    lidar_azimuth_steps: int = 1024
    lidar_max_range: float = 60.0
    lidar_range_noise: float = 0.02
    lidar_dropout: float = 0.02
    lidar_min_range: float = 0.8
    lidar_height: float = 1.0
    robot_body: tuple[float, float, float] | None = (1.1, 0.8, 0.8)
    cell: float = 0.05
    traversable: tuple[str, ...] = field(default_factory=tuple)
    ignore: tuple[str, ...] = ("sky", "void")
    camouflage: float = 0.0
    shadows: bool = False
    sun_radius_deg: float = 1.0
    lighting: str = "default"
    tall_grass: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"dataset.kind={self.kind!r} is not a synthetic scene kind; valid: {', '.join(KINDS)}")
        if not 0 <= self.test_sequences <= self.num_sequences or self.num_sequences < 1:
            raise ValueError(f"need 1 <= num_sequences and 0 <= test_sequences <= num_sequences, "
                             f"got {self.num_sequences}, {self.test_sequences}")
        if self.frames_per_sequence < 1 or self.frame_stride < 1:
            raise ValueError("frames_per_sequence and frame_stride must be >= 1")
        if not self.traversable:
            extra = ("tall_grass",) if self.tall_grass > 0 else ()
            object.__setattr__(self, "traversable", tuple(DEFAULT_TRAVERSABLE[self.kind]) + extra)
        for key in ("camouflage", "tall_grass"):
            if getattr(self, key) < 0:
                raise ValueError(f"dataset.{key} must be >= 0, got {getattr(self, key)}")
        if self.lighting not in LIGHTING_MODES:
            raise ValueError(f"dataset.lighting={self.lighting!r} is not a lighting mode; valid: {', '.join(LIGHTING_MODES)}")
        if self.robot_body is not None:
            body = tuple(float(v) for v in self.robot_body)
            if len(body) != 3 or min(body) <= 0 or body[2] >= self.lidar_height:
                raise ValueError(f"dataset.robot_body must be [length, width, height] > 0 m with height below "
                                 f"lidar_height={self.lidar_height} (the LiDAR sits on top), got {list(self.robot_body)}")
            object.__setattr__(self, "robot_body", body)
        if self.sun_radius_deg <= 0:
            raise ValueError(f"dataset.sun_radius_deg must be > 0, got {self.sun_radius_deg}")

    def fields(self) -> dict:
        """The parameters as a plain dict, without opt-in options left at their off value."""
        d = asdict(self)
        off = {"camouflage": not self.camouflage, "shadows": not self.shadows,
               "sun_radius_deg": not self.shadows, "lighting": self.lighting == "default",
               "tall_grass": not self.tall_grass}
        for key, is_off in off.items():
            if is_off:
                d.pop(key)
        return d

    def optional_classes(self) -> tuple[str, ...]:
        """The opt-in classes this world places (written to its ``classes.yaml``)."""
        return tuple(n for n, on in (("camo_rock", self.camouflage > 0), ("tall_grass", self.tall_grass > 0)) if on)

    def digest(self) -> str:
        blob = json.dumps({"v": GENERATOR_VERSION, **self.fields()}, sort_keys=True, default=list)
        return hashlib.sha1(blob.encode()).hexdigest()[:12]

    @property
    def sequence_names(self) -> list[str]:
        return [f"{self.kind}_{i:02d}" for i in range(self.num_sequences)]

    @property
    def calib(self) -> Calib:
        return Calib(intrinsics(self.image_size, self.hfov_deg),
                     camera_extrinsic(self.camera_offset, self.camera_pitch_deg),
                     tuple(self.image_size), None, self.lidar_height)

    def class_map(self) -> ClassMap:
        return ClassMap(CLASS_NAMES, self.traversable, self.ignore)


def sequence_world(p: SynthParams, i: int):
    """Build sequence ``i``'s world and drive: ``(world, times (T,), T_world_lidar (T, 4, 4),
    frame trajectory indices (F,))``. Deterministic from ``(p.seed, p.kind, i)``."""
    rng = np.random.default_rng([p.seed, KINDS.index(p.kind), i])
    frames_s = (p.frames_per_sequence - 1) * p.frame_stride / p.rate
    duration = frames_s + p.future_seconds
    # the world reaches as far as the sensors do (ahead of the last pose, behind the first)
    reach = max(p.camera_max_range, p.lidar_max_range)
    world = build_world(p.kind, rng, drive_length=p.speed * duration + 2.0, cell=p.cell,
                        behind=min(p.lidar_max_range, 25.0), ahead=reach + 5.0,
                        half_width=min(0.67 * reach, 40.0), camouflage=p.camouflage,
                        ground=tuple(DEFAULT_TRAVERSABLE[p.kind]), tall_grass=p.tall_grass,
                        light_regime=lighting_regime(p.lighting, i, p.num_sequences, p.test_sequences))
    times, poses = trajectory(world.meta["route"], world.height_at, duration=duration, rate=p.rate,
                              speed=p.speed, lidar_height=p.lidar_height)
    idx = np.arange(p.frames_per_sequence) * p.frame_stride
    return world, times, poses, idx


def render_frame(p: SynthParams, world, T_world_lidar: np.ndarray, i: int, k: int):
    """Render frame ``k`` of sequence ``i``: ``(image, pixel classes, points, point classes)``."""
    calib = p.calib
    rng = np.random.default_rng([p.seed, KINDS.index(p.kind), i, k, 7])
    T_world_cam = T_world_lidar @ calib.T_lidar_cam
    image, pcls = render_camera(world, T_world_cam, calib.K, calib.image_size, rng,
                                max_range=p.camera_max_range, shadows=p.shadows,
                                sun_radius_deg=p.sun_radius_deg)
    pts, ptc = render_lidar(world, T_world_lidar, rng, beams=p.lidar_beams, vfov=tuple(p.lidar_vfov),
                            azimuth_steps=p.lidar_azimuth_steps, max_range=p.lidar_max_range,
                            range_noise=p.lidar_range_noise, dropout=p.lidar_dropout,
                            min_range=p.lidar_min_range, body=p.robot_body, lidar_height=p.lidar_height)
    return image, pcls, pts, ptc


def _write_sequence(p: SynthParams, i: int, out: Path, progress=None) -> None:
    from trav.datasets.folder import write_calib_yaml

    name = p.sequence_names[i]
    d = out / name
    world, times, poses, idx = sequence_world(p, i)
    write_calib_yaml(d / "calib.yaml", p.calib)
    ids = [f"{k:06d}" for k in range(len(idx))]
    atomic_write_text(d / "frames.txt", "# frame_id timestamp_seconds\n"
                      + "".join(f"{f} {times[j]:.6f}\n" for f, j in zip(ids, idx, strict=True)))
    tum = Trajectory(times, poses).to_tum()
    atomic_write_text(d / "poses.txt", "# t tx ty tz qx qy qz qw (T_world_lidar, TUM)\n"
                      + "".join(" ".join(f"{v:.9f}" for v in row) + "\n" for row in tum))
    cmap = p.class_map()
    for k, (fid, j) in enumerate(zip(ids, idx, strict=True)):
        image, pcls, pts, ptc = render_frame(p, world, poses[j], i, k)
        write_png(d / "images" / f"{fid}.png", image, rgb=True)
        write_png(d / "classes" / f"{fid}.png", pcls)
        write_png(d / "gt" / f"{fid}.png", cmap(pcls))
        write_scan(d / "lidar" / f"{fid}.bin", pts)
        write_point_labels(d / "point_classes" / f"{fid}.label", ptc)
        if progress is not None:
            progress(1)


def _init_worker() -> None:
    import cv2

    cv2.setNumThreads(1)  # the pool is the parallelism; OpenCV's own threads only contend


def _task(args) -> int:
    p, i, out = args
    _write_sequence(p, i, Path(out), progress=lambda n: None)
    return p.frames_per_sequence


def generate(p: SynthParams, out_dir: str | Path, *, workers: int = 2, progress: bool = True) -> Path:
    """Write the world of ``p`` into ``out_dir`` (created; must not hold another world).

    Writes ``classes.yaml``, ``splits.yaml`` (the last ``test_sequences`` sequences are
    test), ``params.yaml`` and one folder-format sequence per world. Sequences render in a
    pool of ``workers`` processes; ``progress`` shows a tqdm bar over frames."""
    from tqdm import tqdm

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = p.sequence_names
    n_test = p.test_sequences
    split = {"train": names[: len(names) - n_test], "test": names[len(names) - n_test :]}
    atomic_write_text(out / "splits.yaml", yaml.safe_dump(split, sort_keys=False))
    atomic_write_text(out / "classes.yaml", yaml.safe_dump(
        {"names": ontology(p.optional_classes()), "traversable": list(p.traversable), "ignore": list(p.ignore)},
        sort_keys=False))
    atomic_write_text(out / "params.yaml", yaml.safe_dump(
        {"generator_version": GENERATOR_VERSION, **json.loads(json.dumps(p.fields()))}, sort_keys=False))
    total = p.num_sequences * p.frames_per_sequence
    bar = tqdm(total=total, desc=f"synthetic {p.kind} world", unit="frame", disable=not progress)
    workers = max(1, min(int(workers), p.num_sequences))
    if workers == 1:
        for i in range(p.num_sequences):
            _write_sequence(p, i, out, progress=bar.update)
    else:
        # never "fork": forking a process whose torch/OpenMP threads hold locks deadlocks the
        # children (seen in the test suite once torch is imported); forkserver starts clean.
        # Progress is per finished sequence: no queue or manager process to die on the way.
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("forkserver" if "forkserver" in methods else "spawn")
        with ctx.Pool(workers, initializer=_init_worker) as pool:
            for n in pool.imap_unordered(_task, [(p, i, str(out)) for i in range(p.num_sequences)]):
                bar.update(n)
    bar.close()
    return out


def ensure_generated(p: SynthParams, root: str | Path, *, workers: int = 2, progress: bool = True) -> Path:
    """The folder of ``p``'s world under ``root``, generating it on first use.

    ``<root>/<kind>-<digest>/`` with a ``COMPLETE`` marker; generation goes to a temporary
    sibling folder that is renamed into place, so a killed run never leaves a half world and
    two concurrent runs agree on one result."""
    root = Path(root)
    final = root / f"{p.kind}-{p.digest()}"
    if (final / "COMPLETE").is_file():
        return final
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f".tmp-{final.name}-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        generate(p, tmp, workers=workers, progress=progress)
        atomic_write_text(tmp / "COMPLETE", f"generator_version {GENERATOR_VERSION}\n")
        if final.exists() and not (final / "COMPLETE").is_file():
            shutil.rmtree(final, ignore_errors=True)  # a stale, incomplete folder
        try:
            os.rename(tmp, final)
        except OSError:
            if not (final / "COMPLETE").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final
