"""The oracle segmenter (segmenter=oracle) on a hand-made class image: exact candidate masks."""

from __future__ import annotations

import numpy as np
import pytest

from trav.data import Frame
from trav.errors import DataError
from trav.registry import SEGMENTERS
from trav.vision.oracle import OracleSegmenter, class_regions

# 12 x 16 class image (rows v, columns u):
#   class 1 (dirt): two patches, A (rows 0-5, cols 0-5) and B (rows 0-5, cols 8-11), split by
#   a 2-px rut of class 3 (cols 6-7); class 1 again as C (rows 9-11, cols 12-15), far away;
#   class 2 (grass) everywhere else.
CLS = np.full((12, 16), 2, np.int32)
CLS[0:6, 0:6] = 1
CLS[0:6, 6:8] = 3
CLS[0:6, 8:12] = 1
CLS[9:12, 12:16] = 1


def _frame(classes=CLS) -> Frame:
    H, W = classes.shape
    img = (np.arange(H * W * 3) % 251).astype(np.uint8).reshape(H, W, 3)
    return Frame(img, np.zeros((0, 4), np.float32), None, None, 0.0, "s", 0, "0000", pixel_classes=classes)


def _mask(*blocks) -> np.ndarray:
    m = np.zeros(CLS.shape, bool)
    for v0, v1, u0, u1 in blocks:
        m[v0:v1, u0:u1] = True
    return m


A, B, C = (0, 6, 0, 6), (0, 6, 8, 12), (9, 12, 12, 16)


def test_regions_are_connected_components_per_class():
    regions, cls = class_regions(CLS)
    assert len(cls) == 5 and sorted(cls.tolist()) == [1, 1, 1, 2, 3]
    assert len(np.unique(regions[CLS == 1])) == 3


def test_three_candidates_grow_like_sams():
    seg = SEGMENTERS.build({"name": "oracle", "grow_px": 3})  # B's pixels are 3 px from A's
    seg.set_frame(_frame())
    cand = seg.predict([[2.0, 2.0]])  # (u, v) inside A
    np.testing.assert_array_equal(cand.masks[0], _mask(A))          # the region under the point
    np.testing.assert_array_equal(cand.masks[1], _mask(A, B))       # grown across the 2-px rut
    np.testing.assert_array_equal(cand.masks[2], _mask(A, B, C))    # every dirt region
    assert cand.scores[0] > cand.scores[1] > cand.scores[2]         # all consistent: finer first
    assert (cand.masks == (cand.logits > 0)).all()


def test_a_negative_point_removes_its_region_from_every_candidate():
    seg = OracleSegmenter(grow_px=3)
    seg.set_frame(_frame())
    cand = seg.predict([[2.0, 2.0]], [[13.0, 10.0]])  # negative inside C
    np.testing.assert_array_equal(cand.masks[2], _mask(A, B))
    # the negative's activation: minus its distance to the nearest mask pixel (B's corner (11, 5))
    np.testing.assert_allclose(cand.mean_activation([[13.0, 10.0]])[2], -np.hypot(2, 5), rtol=1e-4)
    # the 2-px rut is crossed at grow_px 3 (B's nearest pixel is 3 px away), not at 2
    seg = OracleSegmenter(grow_px=2)
    seg.set_frame(_frame())
    np.testing.assert_array_equal(seg.predict([[2.0, 2.0]]).masks[1], _mask(A))


def test_positives_on_two_classes_and_only_negatives():
    seg = OracleSegmenter()
    seg.set_frame(_frame())
    cand = seg.predict([[2.0, 2.0], [6.5, 2.0]])  # dirt A and the rut (class 3)
    np.testing.assert_array_equal(cand.masks[0], _mask(A, (0, 6, 6, 8)))
    empty = seg.predict(None, [[2.0, 2.0]])
    assert not empty.masks.any() and (empty.logits < 0).all()
    one = seg.predict([[2.0, 2.0]], multimask=False)
    assert len(one) == 1 and np.array_equal(one.masks[0], _mask(A, B))


def test_degraded_oracle_is_seeded_and_changes_the_masks():
    exact = OracleSegmenter()
    exact.set_frame(_frame())
    ref = exact.predict([[2.0, 2.0]]).masks
    noisy = OracleSegmenter(noise={"jitter_px": 2.0, "merge": 0.5, "split": 0.5, "seed": 1})
    noisy.set_frame(_frame())
    a = noisy.predict([[2.0, 2.0]]).masks
    again = OracleSegmenter(noise={"jitter_px": 2.0, "merge": 0.5, "split": 0.5, "seed": 1})
    again.set_frame(_frame())
    np.testing.assert_array_equal(a, again.predict([[2.0, 2.0]]).masks)  # same frame, same draw
    assert not np.array_equal(a, ref)
    with pytest.raises(ValueError, match="unknown keys"):
        OracleSegmenter(noise={"jiter_px": 1})


def test_a_frame_without_class_image_is_a_data_error():
    seg = OracleSegmenter()
    f = _frame()
    f.pixel_classes = None
    with pytest.raises(DataError, match="segmenter=oracle needs the frame's per-pixel class image"):
        seg.set_frame(f)
    with pytest.raises(RuntimeError, match="call set_frame"):
        OracleSegmenter().set_image(_frame().image)
