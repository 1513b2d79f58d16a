"""Table II's baseline networks: the evaa / ftfoot / vstrong losses, the ftfoot / vstrong nets,
the footprint labeler, and experiment=ftfoot end to end on a tiny synthetic world."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

import trav.labelers  # noqa: F401  (registers the labelers)
import trav.losses  # noqa: F401  (registers the losses)
import trav.models  # noqa: F401  (registers the networks)
from tests import labeler_scene as scene
from tests.synthetic_tiny import TINY_OVERRIDES
from trav.models.baselines import densify, surface_normals
from trav.models.module import TravLightningModule
from trav.registry import LABELERS, LOSSES, MODELS
from trav.run import CONF_DIR, run
from trav.stages.context import Footprint


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def batch_of(dense: np.ndarray | torch.Tensor) -> dict:
    return {"dense": torch.as_tensor(np.asarray(dense, np.uint8))}


# ----------------------------------------------------------------------------- losses


def test_evaa_loss_by_hand():
    # p = sigmoid: 0.5, 0.75 / (ignored), 0.25
    logits = torch.tensor([[[[0.0, math.log(3.0)], [5.0, -math.log(3.0)]]]])
    dense = [[[1, 0], [255, 1]]]
    total, parts = LOSSES.build({"name": "evaa", "w_neg": 0.1})(logits, batch_of(dense))
    l2_pos = ((1 - 0.5) ** 2 + (1 - 0.25) ** 2) / 2
    l1_neg = 0.75
    assert float(parts["l2_pos"]) == pytest.approx(l2_pos)
    assert float(parts["l1_neg"]) == pytest.approx(l1_neg)
    assert float(total) == pytest.approx(l2_pos + 0.1 * l1_neg)
    logits[0, 0, 1, 0] = -7.0  # the ignored pixel does not count
    assert float(LOSSES.build({"name": "evaa"})(logits, batch_of(dense))[0]) == pytest.approx(float(total))


def _footprint_batch(B=2, H=24, W=32):
    dense = np.zeros((B, H, W), np.uint8)
    dense[:, H - 8 :, W // 2 - 3 : W // 2 + 3] = 1  # the footprint strip
    dense[:, : H // 4] = 255
    return dense


def test_ftfoot_loss_is_finite_and_pushes_the_footprint_up():
    dense = _footprint_batch()
    torch.manual_seed(0)
    logits = torch.randn(2, 1, *dense.shape[1:], requires_grad=True)
    loss_fn = LOSSES.build({"name": "ftfoot"})
    total, parts = loss_fn(logits, batch_of(dense))
    assert torch.isfinite(total) and set(parts) == {"ce_pos", "ce_neg", "entropy"}
    total.backward()
    pos, neg = torch.as_tensor(dense == 1), torch.as_tensor(dense == 0)
    g = logits.grad[:, 0]
    assert (g[pos] < 0).all()  # descent raises every footprint logit
    # the negatives are down-weighted (FtFoot's ratio 0.1) and far more numerous
    assert g[pos].abs().mean() > 10 * g[neg].abs().mean()
    with torch.no_grad():
        stepped = logits - 5.0 * logits.grad
    p0, p1 = torch.sigmoid(logits.detach()[:, 0]), torch.sigmoid(stepped[:, 0])
    assert p1[pos].mean() > p0[pos].mean() and p1[neg].mean() < p0[neg].mean()
    # no footprint pixel at all: still finite (the CE over positives is 0)
    empty = np.where(dense == 1, 0, dense).astype(np.uint8)
    assert torch.isfinite(loss_fn(logits, batch_of(empty))[0])


def test_vstrong_loss_prefers_embeddings_that_separate_the_classes():
    dense = _footprint_batch()
    pos = torch.as_tensor(dense == 1)
    D, tau = 8, 0.1
    g = torch.Generator().manual_seed(0)
    v = torch.nn.functional.normalize(torch.randn(D, generator=g), dim=0)
    random_emb = torch.nn.functional.normalize(torch.randn(2, D, *dense.shape[1:], generator=g), dim=1)
    # separated: the mask pixels point along v, the rest away from it (plus noise)
    sep = torch.where(pos[:, None], v[None, :, None, None], -v[None, :, None, None])
    sep = torch.nn.functional.normalize(sep + 0.3 * random_emb, dim=1)

    def logits(emb, offset=0.0):
        return (torch.einsum("bdhw,d->bhw", emb, v)[:, None] - offset) / tau

    loss_fn = LOSSES.build({"name": "vstrong"})
    torch.manual_seed(0)
    l_sep, parts = loss_fn(logits(sep), batch_of(dense))
    torch.manual_seed(0)
    l_mixed, _ = loss_fn(logits(random_emb), batch_of(dense))
    assert float(l_sep) < 0.1 * float(l_mixed) and float(parts["logit_gap"]) > 0
    torch.manual_seed(0)  # the softmax cancels the offset: same samples, same loss
    assert float(loss_fn(logits(sep, offset=0.3), batch_of(dense))[0]) == pytest.approx(float(l_sep), rel=1e-5)
    only_pos = np.where(dense == 0, 1, dense).astype(np.uint8)  # no negatives: nothing to contrast
    assert float(loss_fn(logits(sep), batch_of(only_pos))[0]) == 0.0


# ----------------------------------------------------------------------------- networks


def _lidar(B, H, W, seed=0):
    g = torch.Generator().manual_seed(seed)
    lidar = torch.randn(B, 5, H, W, generator=g)
    lidar[:, 4] = lidar[:, 4].abs() * 10 + 1
    return lidar * (torch.rand(B, 1, H, W, generator=g) < 0.1)


@pytest.mark.parametrize("name", ["ftfoot", "vstrong"])
def test_baseline_nets_forward_at_odd_sizes(name: str):
    torch.manual_seed(0)
    cfg = compose_cfg(f"model={name}", "model.image_encoder.weights=null").model
    net = MODELS.build(cfg).eval()
    image, lidar = torch.randn(2, 3, 61, 83), _lidar(2, 61, 83)
    with torch.no_grad():
        out = net(image, lidar if net.uses_lidar else None)
    assert out.shape == (2, 1, 61, 83) and out.dtype == torch.float32 and torch.isfinite(out).all()
    if name == "vstrong":  # logits = cos / tau with offset 0
        assert out.abs().max() <= 1.0 / cfg.temperature + 1e-4
    else:
        with torch.no_grad():  # the geometry reaches the output
            assert not torch.allclose(out, net(image, _lidar(2, 61, 83, seed=1)))
        with pytest.raises(ValueError, match="needs the LiDAR input"):
            net(image, None)


def test_normals_of_a_sparsely_scanned_plane():
    H, W = 40, 60
    v, u = torch.meshgrid(torch.arange(H, dtype=torch.float32), torch.arange(W, dtype=torch.float32), indexing="ij")
    x, y = 20.0 - 0.3 * v, 0.2 * (W / 2 - u)
    z = 0.1 * x - 0.2 * y - 1.0  # a tilted plane: normal along (-0.1, 0.2, 1)
    xyz = torch.stack([x, y, z])[None]
    mask = (torch.rand(1, 1, H, W, generator=torch.Generator().manual_seed(0)) < 0.08).float()
    n, have = surface_normals(xyz * mask, mask)
    assert have.all()
    true = torch.nn.functional.normalize(torch.tensor([-0.1, 0.2, 1.0]), dim=0)
    assert torch.einsum("bchw,c->bhw", n, true).min() > 0.99  # cell averages stay on the plane
    filled, got = densify(xyz * mask, mask)
    assert got.all() and (filled[0, 2] - (0.1 * filled[0, 0] - 0.2 * filled[0, 1] - 1.0)).abs().max() < 1e-4


def test_ftfoot_module_has_no_lidar_pretraining():
    cfg = {"name": "ftfoot", "image_encoder": {"weights": None}}
    module = TravLightningModule(cfg, {"name": "ftfoot"})
    assert module.lidar_head is None
    with pytest.raises(ValueError, match="no LiDAR encoder"):
        TravLightningModule(cfg, {"name": "ftfoot"}, phase="pretrain_lidar")


# ----------------------------------------------------------------------------- labeler


FOOTPRINT = Footprint(sensor_height=1.0, radius=0.5, n_future=100)


def test_footprint_labeler_labels_the_footprint_only():
    seq, region = scene.sequence()
    lab = LABELERS.build(compose_cfg("labeler=footprint").labeler, footprint=FOOTPRINT)
    res = lab.label(seq, seq[0])
    fp = res.debug["footprint"]
    assert res.dense.shape == (scene.H, scene.W) and set(np.unique(res.dense)) == {0, 1}
    assert np.array_equal(res.dense == 1, fp) and len(res.sparse_uv) == 0
    assert (region[fp] == 1).mean() > 0.95  # the robot drove on the road ...
    assert 0.02 < fp[region == 1].mean() < 0.6  # ... but its footprint is a strip of it
    unknown = LABELERS.build(compose_cfg("labeler=footprint", "labeler.negative_value=255").labeler,
                             footprint=FOOTPRINT).label(seq, seq[0])
    assert set(np.unique(unknown.dense[~fp])) == {255}
    # its skip reasons (no pose, no motion, footprint not in view): tests/test_labelers.py
    # test_skip_reasons, parametrised over every labeler


# ----------------------------------------------------------------------------- end to end


def test_experiments_choose_their_plugins():
    want = {"evaa_net": ("evaa", "image_only", "evaa"), "ftfoot": ("footprint", "ftfoot", "ftfoot"),
            "vstrong": ("evaa", "vstrong", "vstrong"), "ours": ("ours", "dual_stream", "refined")}
    for exp, names in want.items():
        cfg = compose_cfg(f"experiment={exp}")
        assert (cfg.labeler.name, cfg.model.name, cfg.loss.name) == names
    assert compose_cfg("experiment=ftfoot").train.pretrain_lidar.enabled is False


def test_ftfoot_experiment_end_to_end(tmp_path: Path):
    """python -m trav.run experiment=ftfoot on a tiny world: footprint labels (no segmenter),
    the guide filter net trained with the footprint loss, evaluated against GT."""
    cfg = compose_cfg(*TINY_OVERRIDES, f"dataset.root={tmp_path / 'world'}", f"paths.labels_dir={tmp_path / 'labels'}",
                      "experiment=ftfoot", "train.image_size=[96,64]", "train.batch_size=2", "label.figures=0",
                      "eval.figures=0", "logger=csv", "trainer.fast_dev_run=true")
    assert cfg.get("segmenter") is None
    m = run(cfg, tmp_path / "run")
    # fast_dev_run labels one batch (train.batch_size=2) of the 3 training frames
    assert m["label/frames_labelled"] == 2 and 0.0 <= m["eval/iou"] <= 1.0
    assert "| ftfoot+ftfoot |" in (tmp_path / "run" / "eval_table.md").read_text()
    assert [p.name.split("-")[1] for p in (tmp_path / "labels").iterdir()] == ["footprint"]
