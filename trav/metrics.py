"""Binary traversability metrics under the paper's protocol (Sec. IV-B): IoU, FPR, FNR, AP,
F1, precision and recall, reported at the threshold with the best F1; GT value 255 is ignored.

Scores are probabilities of "traversable" (any float range); GT is uint8 1/0/255.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

IGNORE = 255


def _flat_valid(scores: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    scores, gt = np.asarray(scores), np.asarray(gt)
    if scores.shape != gt.shape:
        raise ValueError(f"scores shape {scores.shape} != gt shape {gt.shape}")
    keep = gt.ravel() != IGNORE
    s = scores.ravel()[keep].astype(np.float64)
    y = gt.ravel()[keep]
    bad = (y != 0) & (y != 1)
    if bad.any():
        raise ValueError(f"gt must hold 0, 1 or {IGNORE}; found {np.unique(y[bad])[:5]}")
    return s, y.astype(bool)


def confusion_metrics(tp: float, fp: float, fn: float, tn: float) -> dict[str, float]:
    """IoU, FPR, FNR, F1, precision, recall from confusion counts (0 where undefined)."""

    def div(a: float, b: float) -> float:
        return float(a / b) if b > 0 else 0.0

    precision, recall = div(tp, tp + fp), div(tp, tp + fn)
    return {
        "iou": div(tp, tp + fp + fn),
        "fpr": div(fp, fp + tn),
        "fnr": div(fn, fn + tp),
        "f1": div(2 * precision * recall, precision + recall),
        "precision": precision,
        "recall": recall,
    }


def binary_label_metrics(pred: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """Metrics of a hard 0/1 label (e.g. an automatic label, Table I) against GT.

    ``pred`` may hold 255 where the labeler made no decision; those pixels count as
    "not traversable" (a label that abstains does not earn recall).
    """
    p, y = _flat_valid(np.where(np.asarray(pred) == 1, 1.0, 0.0), gt)
    p = p > 0.5
    return confusion_metrics(
        float(np.sum(p & y)), float(np.sum(p & ~y)), float(np.sum(~p & y)), float(np.sum(~p & ~y))
    )


class BestF1Accumulator:
    """Accumulates scores over many frames in a fixed histogram of thresholds, then reports
    every metric at the best-F1 threshold and AP (area under the step-wise PR curve).

    Memory is O(bins), so a whole test split can stream through it. With ``bins`` thresholds
    the best threshold is exact up to the bin width (1/bins for scores in [0, 1]).
    """

    def __init__(self, bins: int = 1000, lo: float = 0.0, hi: float = 1.0):
        self.bins, self.lo, self.hi = int(bins), float(lo), float(hi)
        self.pos = np.zeros(self.bins, np.int64)
        self.neg = np.zeros(self.bins, np.int64)

    def update(self, scores: np.ndarray, gt: np.ndarray) -> None:
        s, y = _flat_valid(scores, gt)
        idx = np.clip(((s - self.lo) / (self.hi - self.lo) * self.bins).astype(np.int64), 0, self.bins - 1)
        self.pos += np.bincount(idx[y], minlength=self.bins)
        self.neg += np.bincount(idx[~y], minlength=self.bins)

    def compute(self) -> dict[str, float]:
        # predicting "traversable" for bin >= k: TP(k) = positives at or above k
        tp = np.cumsum(self.pos[::-1])[::-1].astype(np.float64)
        fp = np.cumsum(self.neg[::-1])[::-1].astype(np.float64)
        P, N = float(self.pos.sum()), float(self.neg.sum())
        fn, tn = P - tp, N - fp
        # counts: where tp + fp = 0, tp = 0 as well, so the max(., 1) makes that precision 0
        prec = tp / np.maximum(tp + fp, 1.0)
        rec = tp / P if P > 0 else np.zeros_like(tp)
        # P and R are 0 or >= 1 / (pixel count): F1 is 0 where both are 0, exactly 2PR/(P+R) elsewhere
        f1 = 2 * prec * rec / np.maximum(prec + rec, np.finfo(np.float64).tiny)
        k = int(np.argmax(f1))
        out = confusion_metrics(tp[k], fp[k], fn[k], tn[k])
        out["threshold"] = self.lo + k * (self.hi - self.lo) / self.bins
        # AP = sum over thresholds (high -> low) of (R_k - R_{k+1}) * P_k, as sklearn/torchmetrics
        rec_next = np.append(rec[1:], 0.0)
        out["ap"] = float(np.sum((rec - rec_next) * prec)) if P > 0 else 0.0
        return out


def best_f1_metrics(scores: np.ndarray | Iterable[np.ndarray], gt: np.ndarray | Iterable[np.ndarray], bins: int = 1000) -> dict[str, float]:
    """Best-F1 metrics of probability maps against GT (one array or an iterable of frames)."""
    acc = BestF1Accumulator(bins)
    if isinstance(scores, np.ndarray):
        acc.update(scores, gt)
    else:
        for s, g in zip(scores, gt, strict=True):
            acc.update(s, g)
    return acc.compute()


class LabelMetricsAccumulator:
    """Sums confusion counts of hard labels over frames (micro average, as the paper's tables)."""

    def __init__(self) -> None:
        self.counts = np.zeros(4, np.float64)  # tp, fp, fn, tn

    def update(self, pred: np.ndarray, gt: np.ndarray) -> None:
        p, y = _flat_valid(np.where(np.asarray(pred) == 1, 1.0, 0.0), gt)
        p = p > 0.5
        self.counts += [np.sum(p & y), np.sum(p & ~y), np.sum(~p & y), np.sum(~p & ~y)]

    def compute(self) -> dict[str, float]:
        return confusion_metrics(*self.counts)


class ClassRateAccumulator:
    """Per semantic class, the share of its pixels predicted traversable at a threshold chosen
    after the pass (the best-F1 one): per-class recall for traversable classes, per-class
    false-positive rate for the others. Memory O(classes x bins), as :class:`BestF1Accumulator`.
    """

    def __init__(self, bins: int = 1000, lo: float = 0.0, hi: float = 1.0):
        self.bins, self.lo, self.hi = int(bins), float(lo), float(hi)
        self.hist: dict[int, np.ndarray] = {}

    def update(self, scores: np.ndarray, classes: np.ndarray) -> None:
        """scores (H, W) float; classes (H, W) integer class ids of the same pixels."""
        scores, classes = np.asarray(scores), np.asarray(classes)
        if scores.shape != classes.shape:
            raise ValueError(f"scores shape {scores.shape} != classes shape {classes.shape}")
        idx = np.clip(((scores.ravel() - self.lo) / (self.hi - self.lo) * self.bins).astype(np.int64),
                      0, self.bins - 1)
        ids, inv = np.unique(classes.ravel(), return_inverse=True)
        counts = np.bincount(inv * self.bins + idx, minlength=len(ids) * self.bins)
        for c, h in zip(ids.tolist(), counts.reshape(len(ids), self.bins), strict=True):
            self.hist[c] = self.hist.get(c, 0) + h

    def rates(self, threshold: float) -> dict[int, tuple[float, int]]:
        """class id -> (share of its pixels with score >= threshold, its pixel count)."""
        k = int(round((threshold - self.lo) / (self.hi - self.lo) * self.bins))
        return {c: (float(h[k:].sum() / h.sum()), int(h.sum())) for c, h in sorted(self.hist.items())
                if h.sum() > 0}
