"""stages=[map] with the real Predictor (a tiny checkpoint trained in the test): the map running
the predictor itself, and stages=[predict,map] in one run; the map's threshold follows the
best-F1 threshold the eval stage stored in the checkpoint unless map.threshold is set."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.synthetic_tiny import TINY_OVERRIDES
from tests.test_predictor import trained  # noqa: F401  (the tiny checkpoint fixture)
from tests.test_run import compose_cfg
from trav.deploy.checkpoint import store_eval_threshold
from trav.deploy.costmap import read_costmap
from trav.run import run

STORED = 0.37  # a threshold no default gives, so the tests tell the sources apart


@pytest.fixture(scope="module")
def evaluated(trained, tmp_path_factory) -> Path:  # noqa: F811
    """The tiny checkpoint with an eval-stage threshold stored in it."""
    ckpt = tmp_path_factory.mktemp("evaluated") / "net.ckpt"
    shutil.copy(trained, ckpt)
    store_eval_threshold(ckpt, STORED, f1=0.5, split="test")
    return ckpt


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("mapworld")


def _base(world: Path, *more: str) -> list[str]:
    return [*TINY_OVERRIDES, f"dataset.root={world}", "map.device=cpu", "predict.device=cpu",
            "predict.figures=0", "predict.video=false", *more]


def test_map_runs_the_predictor_itself(world, evaluated, tmp_path):
    out = tmp_path / "run"
    m = run(compose_cfg(_base(world, "stages=[map]", f"map.checkpoint={evaluated}")), out)
    assert not (out / "predictions").exists()
    assert m["map/frames"] == 3 and m["map/frames_from_network"] == 3 and m["map/frames_from_png"] == 0
    assert m["map/threshold"] == pytest.approx(STORED)
    for k in ("map/iou", "map/geo_iou", "map/sem_iou"):
        assert 0.0 <= m[k] <= 1.0, k
    seq = next(p.name for p in (out / "map").iterdir())
    z = np.load(out / "map" / seq / "layers.npz")
    assert np.isfinite(z["sem_trav"]).sum() > 100  # the network's probabilities reached the map
    # the costmap is cut at the same threshold
    cm = read_costmap(out / "map" / seq / "costmap.yaml")
    known = np.isfinite(z["trav"])
    np.testing.assert_array_equal(cm["occupancy"][known], np.where(z["trav"][known] >= STORED, 0, 100))


def test_predict_then_map_in_one_run(world, evaluated, tmp_path):
    out = tmp_path / "run"
    m = run(compose_cfg(_base(world, "stages=[predict,map]", f"predict.checkpoint={evaluated}")), out)
    assert m["predict/frames"] == 3 and m["map/frames_from_png"] == 3 and m["map/frames_from_network"] == 0
    assert m["predict/threshold"] == pytest.approx(STORED)
    assert m["map/threshold"] == pytest.approx(STORED)
    assert "map/iou" in m
    # an explicit map.threshold wins over the checkpoint's
    m2 = run(compose_cfg(_base(world, "stages=[map]", f"map.predictions={out / 'predictions'}",
                               "map.threshold=0.6")), tmp_path / "explicit")
    assert m2["map/threshold"] == 0.6 and m2["map/frames_from_png"] == 3
    seq = next(p.name for p in (tmp_path / "explicit" / "map").iterdir())
    z = np.load(tmp_path / "explicit" / "map" / seq / "layers.npz")
    cm = read_costmap(tmp_path / "explicit" / "map" / seq / "costmap.yaml")
    known = np.isfinite(z["trav"])
    np.testing.assert_array_equal(cm["occupancy"][known], np.where(z["trav"][known] >= 0.6, 0, 100))


def test_no_network_no_stored_threshold_is_one_half(world, tmp_path):
    m = run(compose_cfg(_base(world, "stages=[map]", "map.semantic=false")), tmp_path / "geo")
    assert m["map/threshold"] == 0.5 and "map/sem_iou" not in m


def test_an_empty_checkpoint_file_is_one_clear_error(world, tmp_path):
    """A half-written (empty) last.ckpt: CheckpointError naming the file, not an IndexError."""
    from trav.deploy.checkpoint import CheckpointError

    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    (out / "checkpoints" / "last.ckpt").write_bytes(b"")
    with pytest.raises(CheckpointError, match="last.ckpt: not a trav checkpoint"):
        run(compose_cfg(_base(world, "stages=[map]")), out)
