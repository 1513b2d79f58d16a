"""Built with nothing but their name, the losses and labelers hold the values of their conf
files (the signature check in test_rules_defaults.py, here through the constructors
themselves), and the scoring functions' defaults give what the conf values give."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from tests import labeler_scene as scene
from trav.registry import LABELERS, LOSSES

CONF = Path(__file__).resolve().parents[2] / "conf"


@pytest.mark.parametrize("name", ["evaa", "ftfoot", "vstrong", "refined", "lovasz_dense"])
def test_a_loss_built_by_name_holds_its_conf_values(name):
    cfg = yaml.safe_load((CONF / "loss" / f"{name}.yaml").read_text())
    loss = LOSSES.build({"name": name})
    for key, value in cfg.items():
        if key != "name" and hasattr(loss, key):
            assert getattr(loss, key) == value, key


@pytest.mark.parametrize("name", ["evaa", "footprint", "ours", "ralcf"])
def test_a_labeler_built_by_name_holds_its_conf_values(name):
    import inspect

    cfg = yaml.safe_load((CONF / "labeler" / f"{name}.yaml").read_text())
    cls = LABELERS.get(name)
    offer = {"segmenter": scene.ColourSAM(), "features": scene.ColourFeatures(),
             "footprint": scene.footprint()}
    params = inspect.signature(cls).parameters
    lab = cls(**{k: v for k, v in offer.items() if k in params})
    checked = 0
    for key, value in cfg.items():
        if key == "name" or not hasattr(lab, key) or (isinstance(value, str) and value.startswith("${")):
            continue
        assert getattr(lab, key) == value, key
        checked += 1
    assert checked >= 2


def test_vstrong_skips_an_image_without_negatives_and_goes_on():
    from trav.losses.baselines import VStrongLoss

    logits = torch.tensor([[[[3.0, 3.0, 3.0]]], [[[1.0, 2.0, 0.0]]]])
    dense = torch.tensor([[[1, 1, 255]], [[1, 1, 0]]], dtype=torch.uint8)  # image 0: no negatives
    total, parts = VStrongLoss()(logits, {"dense": dense})
    sp = lambda z: math.log1p(math.exp(z))  # noqa: E731
    assert float(total) == pytest.approx((sp(0.0 - 1.0) + sp(0.0 - 2.0)) / 2, rel=1e-6)
    assert float(parts["logit_gap"]) == pytest.approx(1.5)


def test_scoring_function_defaults_give_the_conf_values_results():
    from trav.labelers.geometric import ours_point_scores, ralcf_point_scores
    from trav.labelers.similarity import ralcf_camera_score

    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-8, 8, 3000), rng.uniform(-8, 8, 3000), rng.normal(-1, 0.05, 3000)])
    pts[:200, 2] += 0.4  # a few raised points: steps and slopes to score
    far = np.column_stack([rng.uniform(80.2, 80.8, 40), rng.uniform(-0.3, 0.3, 40), rng.normal(-1, 0.05, 40)])
    pts = np.vstack([pts, far])  # between 80 m (max_range) and 81 m: no score
    fp = (np.abs(pts[:, 1]) < 0.6) & (pts[:, 0] > 0)
    fut = np.tile(np.eye(4), (5, 1, 1))
    fut[:, 0, 3] = np.arange(5.0)
    ours = yaml.safe_load((CONF / "labeler" / "ours.yaml").read_text())
    ralcf = yaml.safe_load((CONF / "labeler" / "ralcf.yaml").read_text())
    a = ours_point_scores(pts, fp)
    b = ours_point_scores(pts, fp, tau=ours["tau"], c_step=0.1, c_slope=0.15, w_step=0.5, w_slope=0.5,
                          cell=ours["step_cell"], neighbourhood=ours["step_neighbourhood"],
                          max_range=ours["max_range"])
    np.testing.assert_array_equal(a["t_geo"], b["t_geo"])
    assert np.isnan(a["t_geo"][-40:]).all() and np.isfinite(a["t_geo"][:-40]).mean() > 0.9
    r0 = ralcf_point_scores(pts, fp, fut, np.eye(4), h=1.0)
    r1 = ralcf_point_scores(pts, fp, fut, np.eye(4), h=1.0, height_std=ralcf["height_std"],
                            gradient_std=ralcf["gradient_std"], tau=ralcf["tau"], cell=ralcf["step_cell"],
                            neighbourhood=ralcf["step_neighbourhood"], max_range=ralcf["max_range"])
    np.testing.assert_array_equal(r0, r1)
    assert np.isnan(r0[-40:]).all()
    sim = rng.uniform(0, 1, (4, 5)).astype(np.float32)
    np.testing.assert_array_equal(ralcf_camera_score(sim), ralcf_camera_score(sim, std=ralcf["camera_std"]))


def test_ours_built_by_name_holds_its_conf_values_and_fallbacks():
    """ours keeps its T_geo settings in ``geo``; K and the T_geo constants are per-dataset
    values in conf whose fallbacks (no dataset block) are RELLIS-3D's."""
    from tests.rules.test_rules_defaults import _literal as fallback

    cfg = yaml.safe_load((CONF / "labeler" / "ours.yaml").read_text())
    lab = LABELERS.get("ours")(segmenter=scene.ColourSAM(), features=scene.ColourFeatures(),
                               footprint=scene.footprint())
    assert lab.num_prompts == fallback(cfg["num_prompts"]) == 25
    want = {"c_step": cfg["c_step"], "c_slope": cfg["c_slope"], "w_step": cfg["w_step"], "w_slope": cfg["w_slope"],
            "cell": cfg["step_cell"], "neighbourhood": cfg["step_neighbourhood"], "max_range": cfg["max_range"],
            "step_rule": cfg["step_rule"]}
    assert lab.geo == {k: fallback(v) for k, v in want.items()}
    with pytest.raises(ValueError, match="retrieval must be one of .*got 'max'"):
        LABELERS.get("ours")(segmenter=None, features=None, footprint=None, retrieval="max")


def test_ours_debug_maps_have_their_documented_types():
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    lab = LABELERS.get("ours")(segmenter=scene.ColourSAM(), features=scene.ColourFeatures(),
                               footprint=scene.footprint())
    d = lab.label(seq, seq[0]).debug
    H, W = seq[0].image.shape[:2]
    assert d["scores"].dtype == np.float32 and d["similarity"].dtype == np.float32
    assert d["similarity"].shape == (H, W) and d["sim_mask"].shape == (H, W)
