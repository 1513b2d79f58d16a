"""The prompt candidates of ``ours`` (paper Sec. III-A-3) point by point, worked out by hand:
T_geo strictly above tau_pos (and inside M_sem) is a positive, strictly below tau_neg a
negative; a positive within delta px of any low point is dropped (exactly delta: dropped);
negatives must lie in the dilated SAM mask and outside the footprint."""

from __future__ import annotations

import numpy as np

from tests import labeler_scene as scene
from trav.labelers.ours import OursLabeler

W, H = 192, 100


def _labeler() -> OursLabeler:
    # px values given at the image's own width: delta 5 px, dilation 30 px
    return scene.ours(reference_width=W, delta_px=5, dilation_radius_px=30)


def _masks():
    sem = np.ones((H, W), bool)
    sem[:, :10] = False                # M_sem leaves out the left strip
    sam_fp = np.zeros((H, W), bool)
    sam_fp[40:61, 80:111] = True       # SAM's footprint-prompted mask
    fp = np.zeros((H, W), bool)
    fp[50:61, 90:101] = True           # the footprint
    return sem, sam_fp, fp


POINTS = [  # (u, v), T_geo, expected: "+", "-" or ""
    ((95, 55), 0.95, "+"),    # in the footprint, high, > 5 px from every low point
    ((20, 20), 0.90, ""),     # exactly tau_pos: not a positive
    ((85, 45), 0.10, ""),     # exactly tau_neg: not a negative (and not a low point for delta)
    ((70, 30), 0.05, "-"),    # low, inside the dilated SAM mask, outside the footprint
    ((73, 30), 0.95, ""),     # 3 px from that low point: dropped
    ((75, 30), 0.95, ""),     # exactly 5 px (= delta): dropped
    ((76, 30), 0.95, "+"),    # 6 px: kept
    ((10, 95), 0.05, ""),     # low but far outside the dilated SAM mask
    ((99, 59), 0.05, ""),     # low but inside the footprint (still a low point for delta)
    ((150, 10), np.nan, ""),  # no score
    ((5, 5), 0.95, ""),       # high but outside M_sem
]


def test_prompt_candidates_point_by_point():
    uv = np.array([p for p, _, _ in POINTS], float)
    t = np.array([s for _, s, _ in POINTS])
    pos, neg = _labeler().prompt_candidates(uv, t, *_masks())
    assert pos.dtype == np.float32 and neg.dtype == np.float32
    assert sorted(map(tuple, pos.tolist())) == sorted(tuple(map(float, p)) for p, _, e in POINTS if e == "+")
    assert sorted(map(tuple, neg.tolist())) == sorted(tuple(map(float, p)) for p, _, e in POINTS if e == "-")


def test_a_low_point_inside_the_footprint_still_vetoes_a_near_positive():
    uv = np.array([[95.0, 55.0], [98.0, 55.0]])
    pos, neg = _labeler().prompt_candidates(uv, np.array([0.95, 0.05]), *_masks())
    assert len(pos) == 0 and len(neg) == 0


def test_no_low_point_keeps_every_high_one():
    uv = np.array([[95.0, 55.0], [96.0, 55.0]])
    pos, neg = _labeler().prompt_candidates(uv, np.array([0.95, 0.99]), *_masks())
    assert len(pos) == 2 and neg.shape == (0, 2) and neg.dtype == np.float32


def test_ours_min_travel_and_min_footprint_px_are_its_own():
    import pytest

    from trav.labelers.base import SkipFrame

    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))  # 1 m/s over the 100 future poses

    ours = scene.ours
    ours(min_travel=9.0).label(seq, seq[0])
    with pytest.raises(SkipFrame, match="no future motion"):
        ours(min_travel=11.0).label(seq, seq[0])
    with pytest.raises(SkipFrame, match="footprint not in view"):
        ours(min_footprint_px=10**7).label(seq, seq[0])
