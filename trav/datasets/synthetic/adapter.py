"""The registered ``synthetic`` dataset: generates a world on first use (cached by its
parameters) and reads it back through the ``folder`` adapter, so synthetic and real drives
share one loader code path."""

from __future__ import annotations

from collections.abc import Mapping
from collections.abc import Sequence as Seq

from trav.datasets.folder import FolderDataset
from trav.datasets.synthetic.generate import (
    DEFAULT_IGNORE,
    DEFAULT_TRAVERSABLE,
    SynthParams,
    ensure_generated,
)
from trav.registry import DATASETS


@DATASETS.register("synthetic")
class SyntheticDataset(FolderDataset):
    """trav's embedded procedural world (``docs/synthetic-world.md``).

    Args:
        root: cache folder; the world lands in ``<root>/<kind>-<hash of the parameters>/``.
        kind: ``urban`` (KITTI-360-like), ``offroad`` (RELLIS-3D-like) or ``campus``.
        seed: world seed (same seed and parameters -> byte-identical files).
        num_sequences, test_sequences: sequences generated; the last ``test_sequences`` form
            the test split, the rest train.
        frames_per_sequence: frames rendered per sequence, one every ``frame_stride`` poses
            of the ``rate`` Hz trajectory; ``future_seconds`` of drive follow the last frame.
        image_size: ``[W, H]`` pixels; ``hfov_deg``: horizontal field of view (degrees).
        lidar: ``{beams, vfov: [bottom, top] deg, azimuth_steps, max_range m, range_noise m,
            dropout, min_range m}``; ``lidar_height``: LiDAR height above the ground (m, in
            calib.yaml). ``robot_body``: ``[length, width, height]`` m of the robot's body box
            under the LiDAR, which hides the ground near the robot from it (the blind zone);
            ``null``: no body.
        camera: ``{offset: [x, y, z] m in the LiDAR frame, pitch_deg, max_range}``.
        speed: driving speed (m/s). cell: heightfield cell size (m).
        camouflage: obstacles per 100 m of route that look exactly like the ground around
            them (class ``camo_rock``, GT 0; only geometry tells them); 0 (default) is off.
        shadows: cast shadows, soft over the sun's angular radius ``sun_radius_deg`` (deg).
        lighting: ``default`` (random per sequence) or ``shift`` (midday train sequences,
            evening / overcast test sequences: a domain shift).
        tall_grass: patches of tall grass per 100 m (class ``tall_grass``, traversable; the
            LiDAR sees its blades 0.2-0.5 m up); 0 (default) is off. The appearance traps are
            ``docs/synthetic-world.md``'s; ``dataset=synthetic_hard`` turns them all on.
        traversable: kind -> class names labelled traversable in GT; ``ignore``: class names
            labelled 255. ``traversable_classes`` overrides the kind's list.
        workers: processes that render; ``progress``: show a progress bar.
        split, sequences: as for every dataset (default split from the generated splits.yaml).
    """

    def __init__(
        self,
        *,
        root: str,
        kind: str = "offroad",
        seed: int = 0,
        num_sequences: int = 4,
        test_sequences: int = 1,
        frames_per_sequence: int = 24,
        frame_stride: int = 5,
        rate: float = 10.0,
        future_seconds: float = 12.0,
        speed: float = 1.5,
        image_size: Seq[int] = (320, 192),
        hfov_deg: float = 80.0,
        lidar: Mapping | None = None,
        lidar_height: float = 1.0,
        robot_body: Seq[float] | None = (1.1, 0.8, 0.8),
        camera: Mapping | None = None,
        cell: float = 0.05,
        camouflage: float = 0.0,
        shadows: bool = False,
        sun_radius_deg: float = 1.0,
        lighting: str = "default",
        tall_grass: float = 0.0,
        traversable: Mapping[str, Seq[str]] | None = None,
        ignore: Seq[str] | None = None,
        workers: int = 2,
        progress: bool = True,
        split: dict | None = None,
        sequences: Seq[str] | None = None,
        traversable_classes: Seq[str] | None = None,
        ignore_classes: Seq[str] | None = None,
    ):
        lid = dict(lidar or {})
        cam = dict(camera or {})
        unknown = (set(lid) - {"beams", "vfov", "azimuth_steps", "max_range", "range_noise", "dropout", "min_range"}) | (
            set(cam) - {"offset", "pitch_deg", "max_range"})
        if unknown:
            raise KeyError(f"unknown synthetic sensor keys {sorted(unknown)} (dataset.lidar / dataset.camera)")
        trav_map = {**DEFAULT_TRAVERSABLE, **{k: list(v) for k, v in (traversable or {}).items()}}
        trav = list(traversable_classes) if traversable_classes is not None else trav_map.get(kind, [])
        if tall_grass > 0 and traversable_classes is None and "tall_grass" not in trav:
            trav.append("tall_grass")  # the robot drives through it, as through RELLIS-3D's grass
        ign = list(ignore_classes) if ignore_classes is not None else list(ignore or DEFAULT_IGNORE)
        defaults = SynthParams()
        self.params = SynthParams(
            kind=kind, seed=int(seed), num_sequences=int(num_sequences), test_sequences=int(test_sequences),
            frames_per_sequence=int(frames_per_sequence), frame_stride=int(frame_stride), rate=float(rate),
            future_seconds=float(future_seconds), speed=float(speed),
            image_size=tuple(int(v) for v in image_size), hfov_deg=float(hfov_deg),
            camera_max_range=float(cam.get("max_range", defaults.camera_max_range)),
            camera_offset=tuple(float(v) for v in cam.get("offset", defaults.camera_offset)),
            camera_pitch_deg=float(cam.get("pitch_deg", defaults.camera_pitch_deg)),
            lidar_beams=int(lid.get("beams", defaults.lidar_beams)),
            lidar_vfov=tuple(float(v) for v in lid.get("vfov", defaults.lidar_vfov)),
            lidar_azimuth_steps=int(lid.get("azimuth_steps", defaults.lidar_azimuth_steps)),
            lidar_max_range=float(lid.get("max_range", defaults.lidar_max_range)),
            lidar_range_noise=float(lid.get("range_noise", defaults.lidar_range_noise)),
            lidar_dropout=float(lid.get("dropout", defaults.lidar_dropout)),
            lidar_min_range=float(lid.get("min_range", defaults.lidar_min_range)),
            lidar_height=float(lidar_height), cell=float(cell),
            robot_body=None if robot_body is None else tuple(float(v) for v in robot_body),
            traversable=tuple(trav), ignore=tuple(ign), camouflage=float(camouflage),
            shadows=bool(shadows), sun_radius_deg=float(sun_radius_deg), lighting=str(lighting),
            tall_grass=float(tall_grass),
        )
        folder = ensure_generated(self.params, root, workers=workers, progress=progress)
        self.cache_root = str(root)
        super().__init__(root=str(folder), split=split, sequences=sequences,
                         traversable_classes=traversable_classes, ignore_classes=ignore_classes)

    def load_sequence(self, name: str):
        seq = super().load_sequence(name)
        seq.meta.update(kind=self.params.kind, synthetic=True)
        return seq


@DATASETS.register("synthetic_hard")
class SyntheticHardDataset(SyntheticDataset):
    """The synthetic world with its appearance traps on: the same adapter (and arguments) as
    ``synthetic``, registered under its own name so ``conf/dataset/synthetic_hard.yaml`` (the
    preset: cast shadows, a train/test lighting shift, camouflaged blocks, tall grass) is an
    option of the ``dataset`` group and its label store is its own."""
