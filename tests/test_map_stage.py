"""stages=[map] on a tiny synthetic world (scored against its BEV ground truth) and on a
folder drive (with and without poses), fed by predict-stage PNGs the tests write."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.conftest import write_folder_drive
from tests.synthetic_tiny import TINY_OVERRIDES
from tests.test_run import compose_cfg
from trav.deploy.costmap import read_costmap
from trav.deploy.mapping import LAYERS
from trav.run import run
from trav.stages.context import build_dataset


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("mapworld")


def _write_predictions(cfg, run_dir: Path, prob_of) -> int:
    """predictions/<seq>/<frame_id>.png as the predict stage writes them; returns the count."""
    n = 0
    for seq in build_dataset(cfg.dataset).sequences(str(cfg.map.split)):
        d = run_dir / "predictions" / seq.name
        d.mkdir(parents=True, exist_ok=True)
        for f in seq:
            cv2.imwrite(str(d / f"{f.frame_id}.png"), np.round(255 * prob_of(f)).astype(np.uint8))
            n += 1
    return n


def test_map_on_synthetic_scored_against_bev_gt(world: Path, tmp_path: Path):
    cfg = compose_cfg([*TINY_OVERRIDES, f"dataset.root={world}", "stages=[map]"])
    out = tmp_path / "run"
    n = _write_predictions(cfg, out, lambda f: (f.gt == 1).astype(np.float32))  # a perfect network
    m = run(cfg, out)
    assert m["map/frames"] == n and m["map/frames_from_png"] == n and m["map/skipped_no_pose"] == 0
    for k in ("map/iou", "map/fpr", "map/fnr", "map/geo_iou", "map/sem_iou", "map/common_iou"):
        assert 0.0 <= m[k] <= 1.0, k
    assert m["map/cells"] > 1000
    # every frame's geometric baseline came from some rule (the default: driven, else ring)
    rules = {k: v for k, v in m.items() if k.startswith("map/baseline_")}
    assert sum(rules.values()) == n and set(rules) <= {"map/baseline_driven_frames", "map/baseline_ring_frames",
                                                      "map/baseline_none_frames"}
    assert m["map/sem_iou"] > 0.5  # a perfect network's labels, carried into the map by the scan
    seq = build_dataset(cfg.dataset).sequence_names("test")[0]
    d = out / "map" / seq
    z = np.load(d / "layers.npz")
    assert set(LAYERS) <= set(z.files) and z["trajectory"].shape == (n, 2)
    assert float(z["resolution"]) == pytest.approx(0.1)
    cm = read_costmap(d / "costmap.yaml")
    assert cm["occupancy"].shape == z["trav"].shape and cm["origin"][:2] == pytest.approx(list(z["origin"]))
    known = np.isfinite(z["trav"])
    np.testing.assert_array_equal(cm["occupancy"][known], np.where(z["trav"][known] >= 0.5, 0, 100))
    assert (cm["occupancy"][~known] == -1).all()
    assert (out / "figures" / f"map_{seq}.png").is_file()


def test_geometric_only_and_missing_predictions(world: Path, tmp_path: Path):
    base = [*TINY_OVERRIDES, f"dataset.root={world}", "stages=[map]"]
    m = run(compose_cfg([*base, "map.semantic=false"]), tmp_path / "geo")
    assert "map/geo_iou" in m and "map/sem_iou" not in m
    assert m["map/iou"] == pytest.approx(m["map/geo_iou"])  # the fused layer is the geometric one
    with pytest.raises(FileNotFoundError, match="no prediction there and no checkpoint"):
        run(compose_cfg(base), tmp_path / "none")


def test_folder_drive_with_and_without_poses(tmp_path: Path):
    root = write_folder_drive(tmp_path / "drive")
    cfg = compose_cfg(["dataset=folder", f"dataset.root={root}", "stages=[map]"])
    out = tmp_path / "run"
    n = _write_predictions(cfg, out, lambda f: np.full(f.image.shape[:2], 0.8, np.float32))
    m = run(cfg, out)
    assert m["map/frames"] == n and "map/iou" not in m  # no BEV ground truth outside the synthetic world
    z = np.load(out / "map" / "s1" / "layers.npz")
    sem = z["sem_trav"][np.isfinite(z["sem_trav"])]
    assert len(sem) > 20 and np.allclose(sem, round(0.8 * 255) / 255)
    assert (out / "map" / "s1" / "costmap.pgm").is_file()

    bad = tmp_path / "bad"
    d = bad / "predictions" / "s1"
    d.mkdir(parents=True)
    for f in ("0000", "0001"):
        cv2.imwrite(str(d / f"{f}.png"), np.zeros((10, 10), np.uint8))
    with pytest.raises(ValueError, match="prediction is 10x10 but the camera is 64x48"):
        run(cfg, bad)

    (root / "splits.yaml").unlink()  # a drive without splits: every sequence is mapped
    m = run(compose_cfg(["dataset=folder", f"dataset.root={root}", "stages=[map]", "map.semantic=false"]), tmp_path / "all")
    assert m["map/sequences"] == 2 and m["map/frames"] == 10

    nopose = write_folder_drive(tmp_path / "nopose", with_poses=False)
    m = run(compose_cfg(["dataset=folder", f"dataset.root={nopose}", "stages=[map]", "map.semantic=false"]),
            tmp_path / "np")
    assert m["map/frames"] == 0 and m["map/skipped_no_pose"] == 5 and m["map/sequences"] == 0


# the map stage's predictor branch runs the real Predictor in tests/test_map_predictor.py


def _glitch_drive(tmp_path: Path, jump: float) -> Path:
    """The folder drive with frame 0003 of s1 moved ``jump`` metres along y (a pose glitch)."""
    root = write_folder_drive(tmp_path / "drive")
    poses = root / "s1" / "poses.txt"
    rows = np.loadtxt(poses)
    rows[np.isclose(rows[:, 0], 1.5), 2] += jump  # frame 0003 is at t = 1.5 s
    np.savetxt(poses, rows, fmt="%.6f")
    return root


def test_a_pose_glitch_starts_a_new_segment_not_a_huge_mosaic(tmp_path, caplog):
    root = _glitch_drive(tmp_path, 1e6)
    cfg = compose_cfg(["dataset=folder", f"dataset.root={root}", "stages=[map]", "map.semantic=false"])
    with caplog.at_level("WARNING", logger="trav.stages.build_map"):
        m = run(cfg, tmp_path / "run")
    # frames 0000-0002 | 0003 (the glitch) | 0004: two jumps, three segments of s1's five frames
    assert m["map/pose_jumps"] == 2 and m["map/frames"] == 5 and m["map/sequences"] == 1
    assert "jumps 1e+06 m from frame 0002 to frame 0003" in caplog.text
    for name, n in (("s1", 3), ("s1.1", 1), ("s1.2", 1)):
        z = np.load(tmp_path / "run" / "map" / name / "layers.npz")
        assert len(z["trajectory"]) == n and z["trav"].size < 1000 * 1000
    m = run(compose_cfg(["dataset=folder", f"dataset.root={_glitch_drive(tmp_path / 'b', 5.0)}", "stages=[map]",
                         "map.semantic=false"]), tmp_path / "small")
    assert m["map/pose_jumps"] == 0  # 5 m is under map.max_pose_jump's 10 m: one map


@pytest.mark.parametrize("override, message", [
    ("map.grid.resolution=0", "map.grid.resolution: must be > 0"),
    ("map.grid.resolution=-0.1", "map.grid.resolution: must be > 0"),
    ("map.grid.size=100000", "map.grid: a 100000 m grid at 0.1 m is 1000000x1000000 cells and would take"),
    ("map.grid.w_geo=2", "map.grid: map.w_geo must be in [0, 1]"),
])
def test_bad_grid_is_a_config_error(tmp_path, override, message):
    from trav.errors import ConfigError

    root = write_folder_drive(tmp_path / "drive")
    cfg = compose_cfg(["dataset=folder", f"dataset.root={root}", "stages=[map]", "map.semantic=false", override])
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        run(cfg, tmp_path / "run")


def test_unwritable_map_output_is_a_data_error(tmp_path):
    from trav.errors import DataError

    root = write_folder_drive(tmp_path / "drive")
    cfg = compose_cfg(["dataset=folder", f"dataset.root={root}", "stages=[map]", "map.semantic=false"])
    (tmp_path / "run" / "map").mkdir(parents=True)
    (tmp_path / "run" / "map" / "s1").write_text("a file in the way")
    with pytest.raises(DataError, match=r"map/s1: cannot write the map"):
        run(cfg, tmp_path / "run")
