"""``LabelResult.without_ego`` (the robot's own body out of a label) at the image border and
with the mask as a driver or a PNG gives it: which sparse points fall on the body (the nearest
pixel, points off the image taken to the nearest border pixel), worked out point by point."""

from __future__ import annotations

import numpy as np
import pytest

from trav.labelers.base import LabelResult

H, W = 5, 7


def _ring() -> np.ndarray:
    """The body seen along all four borders of a 5 x 7 image, nothing inside."""
    ego = np.ones((H, W), bool)
    ego[1:-1, 1:-1] = False
    return ego


# (u, v) -> kept? The nearest pixel of each point, clipped into the image; the ring is the body.
POINTS = [
    ((-2.0, 2.0), False),   # off the left edge: pixel (0, 2), on the body
    ((0.0, 2.0), False),    # the left column
    ((6.0, 2.0), False),    # the right column
    ((5.6, 2.0), False),    # rounds to the right column (truncating would give 5, inside)
    ((9.0, 2.0), False),    # off the right edge
    ((3.0, -2.0), False),   # off the top
    ((3.0, 0.0), False),    # the top row
    ((3.0, 4.0), False),    # the bottom row
    ((3.0, 7.0), False),    # off the bottom
    ((6.0, 1.0), False),    # right column, row 1 (u and v differ: column from u, row from v)
    ((1.0, 3.0), True),     # inside
    ((5.0, 1.0), True),
    ((2.6, 2.4), True),     # rounds to (3, 2), inside
]


@pytest.mark.parametrize("as_dtype", [bool, np.uint8])
def test_sparse_points_on_the_body_are_dropped_border_included(as_dtype):
    """A bool mask or a 0/255 uint8 one (as read from a PNG) mean the same body."""
    uv = np.array([p for p, _ in POINTS], np.float32)
    labels = np.arange(len(POINTS)) % 2
    res = LabelResult(np.ones((H, W), np.uint8), uv, labels, debug={"footprint": np.ones((H, W), bool)})
    ego = _ring().astype(as_dtype) * (255 if as_dtype is np.uint8 else 1)
    out = res.without_ego(ego)
    keep = np.array([k for _, k in POINTS])
    np.testing.assert_array_equal(out.sparse_uv, uv[keep])
    np.testing.assert_array_equal(out.sparse_labels, labels[keep])
    want = np.where(_ring(), 255, 1)
    np.testing.assert_array_equal(out.dense, want)
    assert out.dense.dtype == np.uint8
    assert out.debug is res.debug  # the debug maps go along unchanged


def test_an_ego_mask_of_another_size_is_refused_by_name():
    res = LabelResult(np.ones((H, W), np.uint8))
    with pytest.raises(ValueError, match=r"ego mask \(4, 7\) and dense label \(5, 7\) differ in size"):
        res.without_ego(np.zeros((4, 7), bool))
