"""The evaluation protocol (paper Sec. IV-B: every metric at the best-F1 threshold) against
hand-computed values and a brute-force sweep of every threshold, on scores where the rules
disagree (noisy, overlapping classes; the best-accuracy threshold is not the best-F1 one)."""

from __future__ import annotations

import numpy as np
import pytest

from trav.metrics import BestF1Accumulator, best_f1_metrics, confusion_metrics

# ten scores at bin centres (bins = 10), five positives among them, GT 255 ignored
SCORES = np.array([0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95, 0.5, 0.99])
GT = np.array([0, 1, 0, 0, 1, 0, 1, 1, 0, 1, 255, 255], np.uint8)


def test_best_f1_by_hand():
    # predict traversable for s >= t; per threshold t = k/10 the F1 = 2TP / (2TP + FP + FN):
    #   t 0.0 10/15, 0.1 10/14, 0.2 8/13, 0.3 8/12, 0.4 8/11, 0.5 6/10, 0.6 6/9, 0.7 4/8,
    #   0.8 2/7, 0.9 2/6 -> best at t = 0.4: TP 4 (0.45 0.65 0.75 0.95), FP 2 (0.55 0.85),
    #   FN 1 (0.15), TN 3 (0.05 0.25 0.35)
    m = best_f1_metrics(SCORES, GT, bins=10)
    assert m["threshold"] == pytest.approx(0.4)
    assert m["f1"] == pytest.approx(8 / 11)
    assert m["iou"] == pytest.approx(4 / 7)            # TP / (TP + FP + FN)
    assert m["fpr"] == pytest.approx(2 / 5)            # FP / (FP + TN)
    assert m["fnr"] == pytest.approx(1 / 5)            # FN / (FN + TP)
    assert m["precision"] == pytest.approx(4 / 6) and m["recall"] == pytest.approx(4 / 5)
    # AP = sum over the positives, by falling score, of (1/5) x precision at that score:
    # 0.95: 1/1, 0.75: 2/3, 0.65: 3/4, 0.45: 4/6, 0.15: 5/9
    assert m["ap"] == pytest.approx((1 + 2 / 3 + 3 / 4 + 4 / 6 + 5 / 9) / 5)


def brute_force(scores: np.ndarray, gt: np.ndarray, thresholds: np.ndarray) -> tuple[int, dict]:
    """Index of the first threshold with the highest F1 of ``scores >= t``, and its counts."""
    keep = gt != 255
    s, y = scores[keep], gt[keep] == 1
    best, best_k, counts = -1.0, -1, {}
    for k, t in enumerate(thresholds):
        p = s >= t
        tp, fp = int(np.sum(p & y)), int(np.sum(p & ~y))
        fn, tn = int(np.sum(~p & y)), int(np.sum(~p & ~y))
        f1 = 2 * tp / (2 * tp + fp + fn) if tp else 0.0
        if f1 > best:
            best, best_k, counts = f1, k, {"tp": tp, "fp": fp, "fn": fn, "tn": tn, "f1": f1}
    return best_k, counts


@pytest.mark.parametrize("seed", range(4))
def test_best_f1_equals_a_brute_force_sweep_on_noisy_scores(seed):
    rng = np.random.default_rng(seed)
    bins, n = 50, 3000
    y = (rng.random(n) < 0.3).astype(np.uint8)
    # overlapping classes; scores on bin centres so "bin >= k" and "s >= k / bins" agree exactly
    raw = np.clip(0.25 * y + 0.75 * rng.random(n) ** (1.0 + y), 0.0, 0.999)
    s = (np.floor(raw * bins) + 0.5) / bins
    y[rng.random(n) < 0.05] = 255
    thresholds = np.arange(bins) / bins
    k, c = brute_force(s, y, thresholds)
    # the data must tell the rules apart: accuracy's best threshold is elsewhere
    keep = y != 255
    acc = [np.mean((s[keep] >= t) == (y[keep] == 1)) for t in thresholds]
    assert int(np.argmax(acc)) != k
    m = best_f1_metrics(s, y, bins=bins)
    assert m["threshold"] == pytest.approx(thresholds[k])
    assert m["f1"] == pytest.approx(c["f1"])
    tp, fp, fn, tn = c["tp"], c["fp"], c["fn"], c["tn"]
    assert m["iou"] == pytest.approx(tp / (tp + fp + fn))
    assert m["fpr"] == pytest.approx(fp / (fp + tn))
    assert m["fnr"] == pytest.approx(fn / (fn + tp))
    assert m["precision"] == pytest.approx(tp / (tp + fp))
    assert m["recall"] == pytest.approx(tp / (tp + fn))
    # the reported threshold reproduces the reported metrics when applied as a hard label
    hard = confusion_metrics(*[float(v) for v in _counts(s[keep] >= m["threshold"], y[keep] == 1)])
    for key in ("iou", "fpr", "fnr", "f1"):
        assert hard[key] == pytest.approx(m[key]), key


def _counts(p: np.ndarray, y: np.ndarray):
    return np.sum(p & y), np.sum(p & ~y), np.sum(~p & y), np.sum(~p & ~y)


def test_threshold_range_and_frames_stream():
    """lo/hi map the bins onto any score range; frames accumulate as one pool of pixels."""
    acc = BestF1Accumulator(bins=10, lo=-1.0, hi=1.0)
    s2 = SCORES * 2 - 1  # the hand example on [-1, 1]
    acc.update(s2[:5], GT[:5])
    acc.update(s2[5:], GT[5:])
    m = acc.compute()
    assert m["threshold"] == pytest.approx(0.4 * 2 - 1) and m["f1"] == pytest.approx(8 / 11)


def test_confusion_metrics_by_hand_and_when_undefined():
    m = confusion_metrics(tp=6, fp=2, fn=3, tn=9)
    assert m == pytest.approx({"iou": 6 / 11, "fpr": 2 / 11, "fnr": 3 / 9, "f1": 12 / 17,
                               "precision": 6 / 8, "recall": 6 / 9})
    z = confusion_metrics(0, 0, 0, 0)
    assert all(v == 0.0 for v in z.values())


@pytest.mark.parametrize("range_", [None, (-1.0, 3.0, 40)])
def test_class_rates_at_the_best_f1_threshold_are_its_recall_and_fpr(range_):
    """Per-class shares at the best-F1 threshold, weighted by pixels, are exactly the recall
    (traversable classes) and the FPR (the others), for the defaults (``eval.bins``: 1000 on
    [0, 1]) and any other range; scores outside the range fall in the end bins."""
    from trav.metrics import ClassRateAccumulator

    rng = np.random.default_rng(7)
    classes = rng.integers(0, 4, 20000)
    gt = np.isin(classes, [0, 1]).astype(np.uint8)
    if range_ is None:
        lo, hi = 0.0, 1.0
        acc, rates = BestF1Accumulator(), ClassRateAccumulator()
        ref = best_f1_metrics
    else:
        lo, hi, bins = range_
        acc, rates = BestF1Accumulator(bins, lo, hi), ClassRateAccumulator(bins, lo, hi)
        ref = None
    span = hi - lo
    s = lo + span * np.clip(0.3 * gt + 0.7 * rng.random(20000) + rng.normal(0, 0.1, 20000), -0.2, 1.2)
    acc.update(s, gt)
    rates.update(s, classes)
    m = acc.compute()
    if ref is not None:
        assert ref(s, gt) == pytest.approx(m)
    assert lo < m["threshold"] < hi
    r = rates.rates(m["threshold"])
    assert sum(n for _, n in r.values()) == 20000

    def weighted(ids):
        return sum(r[c][0] * r[c][1] for c in ids) / sum(r[c][1] for c in ids)

    assert weighted([0, 1]) == pytest.approx(m["recall"], abs=1e-12)
    assert weighted([2, 3]) == pytest.approx(m["fpr"], abs=1e-12)
    # and by hand, at any bin edge: the share of each class's scores at or above it
    n_bins = 1000 if range_ is None else range_[2]
    for k in (1, n_bins // 3, n_bins // 2 + 1, n_bins - 1):
        t = lo + k * span / n_bins
        for c, (share, _) in rates.rates(t).items():
            assert share == pytest.approx(np.mean(s[classes == c] >= t), abs=1e-12), (k, c)


def test_hard_label_metrics_by_hand():
    """Four different confusion counts (TP 3, FP 1, FN 2, TN 4), so swapping any two shows."""
    from trav.metrics import LabelMetricsAccumulator, binary_label_metrics

    gt = np.array([1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 255], np.uint8)
    pred = np.array([1, 1, 1, 0, 255, 1, 0, 0, 0, 0, 1], np.uint8)  # 255: abstains, counts as 0
    want = {"iou": 3 / 6, "fpr": 1 / 5, "fnr": 2 / 5, "f1": 6 / 9, "precision": 3 / 4, "recall": 3 / 5}
    assert binary_label_metrics(pred, gt) == pytest.approx(want)
    acc = LabelMetricsAccumulator()
    acc.update(pred[:5], gt[:5])
    acc.update(pred[5:], gt[5:])
    assert acc.compute() == pytest.approx(want)


def test_best_f1_over_a_list_of_frames_is_the_pooled_pixels():
    rng = np.random.default_rng(3)
    s = [rng.random((4, 5)), rng.random((3, 2)), rng.random((6,))]
    g = [rng.integers(0, 2, x.shape).astype(np.uint8) for x in s]
    pooled = best_f1_metrics(np.concatenate([x.ravel() for x in s]),
                             np.concatenate([x.ravel() for x in g]), bins=50)
    assert best_f1_metrics(s, g, bins=50) == pytest.approx(pooled)
    assert best_f1_metrics(iter(s), iter(g), bins=50) == pytest.approx(pooled)
    with pytest.raises(ValueError):  # a frame without its GT is an error, not silently dropped
        best_f1_metrics(s, g[:2], bins=50)


def test_a_class_with_a_single_pixel_is_reported():
    from trav.metrics import ClassRateAccumulator

    acc = ClassRateAccumulator(bins=10)
    acc.update(np.array([[0.05, 0.95, 0.65]]), np.array([[4, 9, 9]]))
    assert acc.rates(0.5) == {4: (0.0, 1), 9: (1.0, 2)}


def test_best_f1_when_the_best_threshold_has_precision_plus_recall_at_most_one():
    """2 positives in 20: one scored high beside one negative, one scored low. The best F1 is
    for t in (0.5, 0.95] (P = R = 1/2, F1 = 1/2; the lowest bin edge, 0.6, is reported), not
    at t = 0 (P = 1/10, R = 1, F1 = 2/11)."""
    s = np.array([0.95, 0.95, 0.05] + [0.5] * 17)
    gt = np.array([1, 0, 1] + [0] * 17, np.uint8)
    m = best_f1_metrics(s, gt, bins=10)
    assert m["threshold"] == pytest.approx(0.6) and m["f1"] == pytest.approx(0.5)
    assert (m["precision"], m["recall"]) == pytest.approx((0.5, 0.5))
    # AP: positive 1 at precision 1/2 (the tie at 0.95 counts both), positive 2 at 2/20
    assert m["ap"] == pytest.approx((0.5 + 2 / 20) / 2)


def test_one_positive_and_no_positive():
    m = best_f1_metrics(np.array([0.15, 0.75, 0.35]), np.array([0, 1, 0], np.uint8), bins=10)
    assert m["threshold"] == pytest.approx(0.4) and m["ap"] == pytest.approx(1.0)  # any t in (0.35, 0.75]
    assert m["iou"] == 1.0 and m["fpr"] == 0.0
    # no positive GT: nothing to find; every metric is defined (0), the FPR of "all traversable" 1
    m = best_f1_metrics(np.array([0.15, 0.75, 0.35]), np.zeros(3, np.uint8), bins=10)
    assert m == pytest.approx({"iou": 0.0, "fpr": 1.0, "fnr": 0.0, "f1": 0.0, "precision": 0.0,
                               "recall": 0.0, "threshold": 0.0, "ap": 0.0})


def test_ratios_with_a_denominator_of_one():
    m = confusion_metrics(tp=1, fp=0, fn=0, tn=1)
    assert m == pytest.approx({"iou": 1.0, "fpr": 0.0, "fnr": 0.0, "f1": 1.0, "precision": 1.0, "recall": 1.0})
    assert confusion_metrics(tp=0, fp=1, fn=1, tn=0)["fpr"] == 1.0


def test_bad_gt_error_names_the_values():
    from trav.metrics import binary_label_metrics

    gt = np.array([0, 1, 2, 3, 4, 5, 6, 7, 255], np.uint8)
    with pytest.raises(ValueError, match=r"gt must hold 0, 1 or 255; found \[2 3 4 5 6\]$"):
        binary_label_metrics(np.zeros(9), gt)
