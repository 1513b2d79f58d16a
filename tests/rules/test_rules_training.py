"""The training rules against values computed by hand: the refined loss on a 4x4 example
(Lovász term, sparse BCE term, their weight lambda_s) and the rasterisation of conflicting
sparse LiDAR labels (a 0 wins over a 1 in the same pixel)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from trav.datasets.datamodule import rasterise_sparse
from trav.losses.refined import RefinedLoss, sparse_bce
from trav.registry import LOSSES
from trav.run import CONF_DIR

I = 255  # noqa: E741  (the ignore value)
# float32 logits, as the network gives: the hand values below hold to ~1e-7


def four_by_four():
    """One 4x4 image. dense_masked: 12 labelled pixels (6 ones, 6 zeros), 4 ignored. Logits
    are +-2 (confidently right) except two mistakes: A (label 1, logit -0.5) and B (label 0,
    logit 0). Sparse LiDAR labels on three pixels: a right 1 (logit 2), a right 0 (logit -2)
    and B's pixel, labelled 0."""
    y = np.array([[1, 1, 1, I],
                  [1, 1, 1, I],     # A = (1, 2): label 1, logit -0.5
                  [0, 0, 0, I],     # B = (2, 2): label 0, logit 0
                  [0, 0, 0, I]])
    logits = np.where(y == 1, 2.0, -2.0)
    logits[1, 2], logits[2, 2] = -0.5, 0.0
    logits[:, 3] = 7.0  # ignored column: any value
    sparse = np.full((4, 4), I)
    sparse[0, 0], sparse[3, 0], sparse[2, 2] = 1, 0, 0
    # dense (unmasked) differs from dense_masked on the ignored column: the refined loss must
    # read dense_masked
    dense = y.copy()
    dense[:, 3] = 0
    t = lambda a, dt: torch.tensor(a, dtype=dt)[None]  # noqa: E731
    return t(logits, torch.float32)[:, None], {
        "dense": t(dense, torch.uint8), "dense_masked": t(y, torch.uint8), "sparse": t(sparse, torch.uint8)}


# Hand computation (Berman et al.: sort the hinge errors max(0, 1 - s y), y in {-1, +1},
# decreasingly; weight each by the increment of Delta_J(M) = |M| / |{y=1} u M|):
#   hinge errors: A 1 - (-0.5)(+1) = 1.5, B 1 - (0)(-1) = 1.0, the ten others 1 - 2 = -1 -> 0
#   Delta_J({A}) = 1/6 (A is one of the 6 positives), Delta_J({A, B}) = 2/7
LOVASZ = 1.5 * (1 / 6) + 1.0 * (2 / 7 - 1 / 6)                         # = 0.369047...
# BCE with logits: -log sigmoid(2) for the right 1, -log(1 - sigmoid(-2)) for the right 0
# (both log(1 + e^-2)), log 2 for B (logit 0, label 0); mean over the 3 labelled pixels
SPARSE_CE = (2 * math.log1p(math.exp(-2.0)) + math.log(2.0)) / 3       # = 0.315668...


def test_refined_loss_by_hand():
    logits, batch = four_by_four()
    total, parts = RefinedLoss()(logits, batch)  # the code's default lambda_s
    assert parts["lovasz"].item() == pytest.approx(LOVASZ, abs=1e-6)
    assert parts["sparse_ce"].item() == pytest.approx(SPARSE_CE, abs=1e-6)
    # "lambda_s = 0.4"
    assert total.item() == pytest.approx(LOVASZ + 0.4 * SPARSE_CE, abs=1e-6)  # 0.495314...


def test_refined_loss_from_the_config_by_hand():
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config")
    from omegaconf import OmegaConf

    loss = LOSSES.build(OmegaConf.to_container(cfg.loss, resolve=True))
    logits, batch = four_by_four()
    assert loss(logits, batch)[0].item() == pytest.approx(LOVASZ + 0.4 * SPARSE_CE, abs=1e-6)


@pytest.mark.parametrize("lambda_s", [0.0, 0.4, 1.0, 2.5])
def test_lambda_s_weighs_only_the_sparse_term(lambda_s):
    logits, batch = four_by_four()
    total, parts = LOSSES.build({"name": "refined", "lambda_s": lambda_s})(logits, batch)
    assert total.item() == pytest.approx(LOVASZ + lambda_s * SPARSE_CE, abs=1e-6)
    assert parts["lovasz"].item() == pytest.approx(LOVASZ, abs=1e-6)


def test_sparse_ce_target_direction():
    """A logit that agrees with its sparse label costs less than one that disagrees; the
    gradient pushes the logit towards the label."""
    logits, batch = four_by_four()
    logits = logits.clone().requires_grad_(True)
    ce = sparse_bce(logits, batch["sparse"])
    ce.backward()
    g = logits.grad[0, 0]  # d mean BCE / d logit = (sigmoid(logit) - label) / 3
    assert g[2, 2].item() == pytest.approx((1 / (1 + math.exp(0.0)) - 0.0) / 3, abs=1e-6)  # B: up costs
    assert g[0, 0].item() == pytest.approx((1 / (1 + math.exp(-2.0)) - 1.0) / 3, abs=1e-6)  # < 0
    assert g[3, 0].item() == pytest.approx(1 / (1 + math.exp(2.0)) / 3, abs=1e-6)           # > 0
    assert (g[batch["sparse"][0] == I] == 0).all()


def test_lovasz_dense_ablation_by_hand():
    """w/o refined loss: the Lovász hinge on the unmasked dense label, no CE. Column 3 is now
    labelled 0 with logit 7: four more mistakes with hinge error 1 + 7 = 8, sorted first."""
    logits, batch = four_by_four()
    total, parts = LOSSES.build({"name": "lovasz_dense"})(logits, batch)
    # errors sorted: 8, 8, 8, 8 (negatives, |M| = 1..4 over |{y=1} u M| = 6 + |M|), then
    # A 1.5 (a positive: 5 / 10), then B 1.0 (6 / 11)
    d = [0.0, 1 / 7, 2 / 8, 3 / 9, 4 / 10, 5 / 10, 6 / 11]
    errors = [8.0, 8.0, 8.0, 8.0, 1.5, 1.0]
    expect = sum(e * (d[i + 1] - d[i]) for i, e in enumerate(errors))
    assert total.item() == pytest.approx(expect, abs=1e-6) and set(parts) == {"lovasz"}


# -- rasterisation of the sparse label ------------------------------------------------------

def test_conflicting_sparse_labels_a_zero_wins():
    # four points of a 40 x 20 image -> a 4 x 2 map (scale 0.1): three pairs share a pixel
    uv = np.array([[1.0, 1.0], [9.9, 9.9],      # pixel (0, 0): a 1 then a 0
                   [15.0, 2.0], [12.0, 8.0],    # pixel (v 0, u 1): a 0 then a 1
                   [25.0, 15.0], [29.0, 11.0],  # pixel (1, 2): two 1s
                   [35.0, 5.0]])                # pixel (0, 3): one 0
    lab = np.array([1, 0, 0, 1, 1, 1, 0], np.uint8)
    out = rasterise_sparse(uv, lab, (2, 4), (0.1, 0.1))
    expect = np.array([[0, 0, I, 0],
                       [I, I, 1, I]], np.uint8)
    np.testing.assert_array_equal(out, expect)
    # the order of the points does not matter
    for perm in ([6, 5, 4, 3, 2, 1, 0], [1, 0, 3, 2, 5, 4, 6], [3, 0, 6, 2, 5, 1, 4]):
        np.testing.assert_array_equal(rasterise_sparse(uv[perm], lab[perm], (2, 4), (0.1, 0.1)), expect)


def test_many_ones_do_not_outvote_one_zero():
    uv = np.array([[0.2, 0.3]] * 9 + [[0.7, 0.1]], np.float32)
    lab = np.array([1] * 9 + [0], np.uint8)
    assert rasterise_sparse(uv, lab, (3, 3), (1.0, 1.0))[0, 0] == 0
    assert rasterise_sparse(uv[:9], lab[:9], (3, 3), (1.0, 1.0))[0, 0] == 1


def test_rasterise_scales_floors_and_clips():
    uv = np.array([[0.0, 0.0], [199.9, 99.9], [250.0, -5.0], [99.0, 49.0]])
    lab = np.array([1, 0, 1, 0], np.uint8)
    out = rasterise_sparse(uv, lab, (10, 20), (0.1, 0.1))  # 200 x 100 image -> 20 x 10 map
    assert out[0, 0] == 1 and out[9, 19] == 0 and out[0, 19] == 1 and out[4, 9] == 0
    assert (out != I).sum() == 4
    assert (rasterise_sparse(np.zeros((0, 2)), np.zeros(0, np.uint8), (2, 3), (1, 1)) == I).all()


# -- losses: the less travelled paths --------------------------------------------------------

def test_lovasz_by_hand_on_one_and_two_pixels_and_empty():
    from trav.losses.lovasz import lovasz_hinge_flat

    # one positive pixel, logit -0.5: error 1.5, Delta_J({a}) = 1
    assert lovasz_hinge_flat(torch.tensor([-0.5]), torch.tensor([1])).item() == pytest.approx(1.5)
    # labels (1, 0), logits (-1, 1): errors 2 and 2; Delta_J 1 then 1 (or 1/2 then 1): 2 either way
    assert lovasz_hinge_flat(torch.tensor([-1.0, 1.0]), torch.tensor([1, 0])).item() == pytest.approx(2.0)
    empty = lovasz_hinge_flat(torch.zeros(0), torch.zeros(0))
    assert empty.item() == 0.0
    # half precision (autocast) is computed in float32
    lg = torch.tensor([-0.5, 2.0, 0.0, -2.0])
    lb = torch.tensor([1, 1, 0, 0])
    assert lovasz_hinge_flat(lg.half(), lb).item() == pytest.approx(lovasz_hinge_flat(lg, lb).item(), abs=1e-6)


def test_lovasz_over_the_whole_batch_is_not_the_mean_per_image():
    from trav.losses.lovasz import lovasz_hinge, lovasz_hinge_flat

    logits, batch = four_by_four()
    lg2 = torch.cat([logits, -logits])  # a second image, all wrong
    lb2 = torch.cat([batch["dense_masked"]] * 2)
    valid = lb2 != I
    pooled = lovasz_hinge_flat(lg2[:, 0][valid], lb2[valid]).item()
    assert lovasz_hinge(lg2, lb2, per_image=False).item() == pytest.approx(pooled)
    assert pooled != pytest.approx(lovasz_hinge(lg2, lb2).item())
    per = [lovasz_hinge_flat(lg2[i, 0][valid[i]], lb2[i][valid[i]]).item() for i in range(2)]
    assert lovasz_hinge(lg2, lb2).item() == pytest.approx(sum(per) / 2)
    # the losses pass their per_image and ignore_index on
    for name, key in (("refined", "dense_masked"), ("lovasz_dense", "dense")):
        b = {k: torch.cat([v] * 2) for k, v in batch.items()}
        b[key] = lb2
        got = LOSSES.build({"name": name, "per_image": False})(lg2, b)[1]["lovasz"].item()
        assert got == pytest.approx(pooled), name


def test_losses_honour_another_ignore_value():
    logits, batch = four_by_four()
    batch["dense"] = batch["dense_masked"].clone()  # dense with ignored pixels too
    seven = {k: torch.where(v == I, torch.tensor(7, dtype=torch.uint8), v) for k, v in batch.items()}
    for name in ("refined", "lovasz_dense"):
        ref = LOSSES.build({"name": name})(logits, batch)[0].item()
        assert LOSSES.build({"name": name, "ignore_index": 7})(logits, seven)[0].item() == pytest.approx(ref, abs=1e-6)


def test_sparse_bce_without_labels_is_zero():
    logits = torch.full((1, 1, 4, 4), 3.0, requires_grad=True)
    ce = sparse_bce(logits, torch.full((1, 4, 4), I, dtype=torch.uint8))
    assert ce.item() == 0.0
    ce.backward()
    assert (logits.grad == 0).all()


@pytest.mark.parametrize("radius", [None, 3])
def test_mask_conflicts_masks_a_disc_around_each_conflicting_label(radius):
    """A sparse 0 inside dense 1s masks the dense pixels within an elliptic disc of ``radius``
    (default 5, ``train.sparse_dilation``) around it; a sparse 1 there masks nothing."""
    import cv2

    from trav.losses.refined import mask_conflicts

    r = 5 if radius is None else radius
    dense = np.ones((21, 21), np.uint8)
    sparse = np.full((21, 21), I, np.uint8)
    sparse[10, 10] = 0
    sparse[2, 2] = 1  # agrees with the dense label: no effect
    kw = {} if radius is None else {"radius": radius}
    disc = np.zeros((21, 21), bool)
    disc[10 - r:10 + r + 1, 10 - r:10 + r + 1] = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)) > 0
    assert disc[10, 10 + r] and disc[10 + r, 10] and not disc[10 + r, 10 + r]  # a disc, not a square
    for label in (1, 0):  # a sparse 0 among dense 1s, and a sparse 1 among dense 0s
        d = dense if label == 1 else 1 - dense
        sp = np.where(sparse == I, I, np.where(label == 1, sparse, 1 - sparse)).astype(np.uint8)
        out = mask_conflicts(d, sp, **kw)
        np.testing.assert_array_equal(out == I, disc)
        assert (out[~disc] == label).all()


# -- the baselines' losses (Table II), by hand ----------------------------------------------


def _dense_batch(dense) -> dict:
    return {"dense": torch.as_tensor(np.asarray(dense, np.uint8))}


@pytest.mark.parametrize("kw", [{}, {"lamb_ce": 2.0, "ratio": 0.5, "lamb_se": 0.3}])
def test_ftfoot_loss_by_hand(kw):
    """p = sigmoid(logit) = 0.5 (footprint), 0.75 (negative), ignored, 0.25 (footprint):
    CE_pos = (ln 2 + ln 4) / 2, CE_neg = ln 4, H = mean binary entropy over all 4 pixels."""
    from trav.losses.baselines import FtFootLoss

    logits = torch.tensor([[[[0.0, math.log(3.0)], [5.0, -math.log(3.0)]]]])
    dense = [[[1, 0], [255, 1]]]
    total, parts = FtFootLoss(**kw)(logits, _dense_batch(dense))
    lamb_ce, ratio, lamb_se = kw.get("lamb_ce", 5.0), kw.get("ratio", 0.1), kw.get("lamb_se", 1.0)
    ce_pos = (math.log(2) + math.log(4)) / 2
    ce_neg = math.log(4)

    def h(p):
        return -(p * math.log(p) + (1 - p) * math.log(1 - p))

    ent = (h(0.5) + h(0.75) + h(1 / (1 + math.exp(-5))) + h(0.25)) / 4
    assert float(parts["ce_pos"]) == pytest.approx(ce_pos, rel=1e-6)
    assert float(parts["ce_neg"]) == pytest.approx(ce_neg, rel=1e-6)
    assert float(parts["entropy"]) == pytest.approx(ent, rel=1e-6)
    assert float(total) == pytest.approx(lamb_ce * (ce_pos + ratio * ce_neg) + lamb_se * ent, rel=1e-6)
    # a 3-d (B, H, W) logit map is read the same as (B, 1, H, W)
    assert float(FtFootLoss(**kw)(logits[:, 0], _dense_batch(dense))[0]) == pytest.approx(float(total))


def test_evaa_loss_weights_and_empty_classes():
    from trav.losses.baselines import EvaaLoss

    logits = torch.tensor([[[[0.0, math.log(3.0)], [5.0, -math.log(3.0)]]]], requires_grad=True)
    total, parts = EvaaLoss(w_neg=0.5)(logits, _dense_batch([[[1, 0], [255, 1]]]))
    assert float(total.detach()) == pytest.approx(((0.5 ** 2 + 0.75 ** 2) / 2) + 0.5 * 0.75)
    # no negatives: the L1 term is 0 (not NaN) and still part of the graph
    total, parts = EvaaLoss()(logits, _dense_batch([[[1, 1], [255, 1]]]))
    assert float(parts["l1_neg"]) == 0.0 and torch.isfinite(total.detach())
    total.backward()
    assert logits.grad is not None and logits.grad[0, 0, 1, 0] == 0


def test_vstrong_loss_by_hand():
    """One image, every sample taken (fewer pixels than num_pos / num_neg): positives
    l = 1, 2, negatives 0, -1: L = mean_p softplus(logsumexp(ln) - lp); an image without
    negatives adds nothing; the logit gap is mean(lp) - mean(ln) = 2."""
    from trav.losses.baselines import VStrongLoss

    logits = torch.tensor([[[[1.0, 2.0, 0.0, -1.0, 9.0]]],
                           [[[3.0, 3.0, 3.0, 3.0, 3.0]]]])
    dense = [[[1, 1, 0, 0, 255]], [[1, 1, 1, 255, 255]]]
    total, parts = VStrongLoss()(logits, _dense_batch(dense))
    lse = math.log(math.exp(0.0) + math.exp(-1.0))
    sp = lambda z: math.log1p(math.exp(z))  # noqa: E731
    expected = (sp(lse - 1.0) + sp(lse - 2.0)) / 2
    assert float(total) == pytest.approx(expected, rel=1e-6)
    assert float(parts["infonce"]) == pytest.approx(expected, rel=1e-6)
    assert float(parts["logit_gap"]) == pytest.approx(2.0)
    # nothing to contrast anywhere: 0 with a graph
    x = torch.zeros(1, 1, 1, 3, requires_grad=True)
    zero, p = VStrongLoss()(x, _dense_batch([[[1, 1, 255]]]))
    assert float(zero) == 0.0 and zero.requires_grad and set(p) == {"infonce"}


def test_vstrong_samples_num_pos_and_num_neg_per_image():
    from trav.losses.baselines import VStrongLoss

    vals = torch.arange(10.0)
    torch.manual_seed(0)
    s = VStrongLoss._sample(vals, 4)
    assert s.shape == (4,) and set(s.tolist()) <= set(vals.tolist())
    assert VStrongLoss._sample(vals, 10) is vals and VStrongLoss._sample(vals, 11) is vals
    loss = VStrongLoss(num_pos=1, num_neg=2)
    assert (loss.num_pos, loss.num_neg, loss.ignore_index) == (1, 2, 255)
    # one positive sampled of three equal ones, two negatives of four equal: the loss is exact
    logits = torch.tensor([[[[2.0, 2.0, 2.0, 0.0, 0.0, 0.0, 0.0]]]])
    dense = [[[1, 1, 1, 0, 0, 0, 0]]]
    torch.manual_seed(0)
    total, _ = loss(logits, _dense_batch(dense))
    assert float(total) == pytest.approx(math.log1p(math.exp(math.log(2.0) - 2.0)), rel=1e-6)
    # with every sample (defaults) the four negatives count
    assert float(VStrongLoss()(logits, _dense_batch(dense))[0]) == pytest.approx(
        math.log1p(math.exp(math.log(4.0) - 2.0)), rel=1e-6)
    # any value other than 0 and 1 is left out (255 by convention): no negatives, nothing to contrast
    assert float(VStrongLoss()(logits, _dense_batch([[[1, 1, 1, 7, 7, 7, 255]]]))[0]) == 0.0
