"""The polygon fill under every footprint mask (``_fill``): a triangle is filled, a polygon
with a NaN or infinite vertex or fewer than 3 vertices is left out without stopping the
others, and vertices a billion pixels off the image (a footprint point just in front of the
near plane projects there) are clipped first, on both sides, so the fixed-point coordinates
never leave int32."""

from __future__ import annotations

import numpy as np

from trav.geometry.footprint import _fill


def _canvas() -> np.ndarray:
    return np.zeros((20, 30), np.uint8)


def test_a_triangle_is_filled_and_bad_polygons_are_skipped_not_fatal():
    tri = np.array([[2.0, 2.0], [12.0, 2.0], [2.0, 12.0]])
    bad = [np.array([[0.0, 0.0], [np.nan, 5.0], [5.0, 5.0], [0.0, 5.0]]),
           np.array([[0.0, 0.0], [np.inf, 5.0], [5.0, 5.0]]),
           np.array([[0.0, 0.0], [29.0, 19.0]])]
    m = _canvas()
    _fill(m, [*bad, tri, *bad])
    v, u = np.nonzero(m)
    assert m.sum() > 40
    # the pixels set are those of the triangle u, v >= 2, u + v <= 14 (its outline included)
    assert u.min() == 2 and v.min() == 2 and (u + v).max() == 14
    assert m[2, 12] and m[12, 2] and m[7, 7] and not m[8, 8]
    alone = _canvas()
    _fill(alone, bad)
    assert not alone.any()


def test_vertices_far_off_the_image_are_clipped_before_fixed_point():
    """Unclipped, 1e9 px is 1.6e10 in fixed point: out of int32, which NumPy's cast warns of
    (and turns into whatever the platform gives)."""
    import warnings

    warnings.simplefilter("error")  # inside pytest's per-test warnings context
    # a quarter-plane corner at (10, 5) reaching 1e9 px right and down: the image's lower right
    far = _canvas()
    _fill(far, [np.array([[10.0, 5.0], [1e9, 5.0], [1e9, 1e9], [10.0, 1e9]])])
    want = np.zeros_like(far)
    want[5:, 10:] = 1
    np.testing.assert_array_equal(far, want)
    # and up-left: the image's upper left, to (10, 5)
    far = _canvas()
    _fill(far, [np.array([[-1e9, -1e9], [10.0, -1e9], [10.0, 5.0], [-1e9, 5.0]])])
    want = np.zeros_like(far)
    want[:6, :11] = 1
    np.testing.assert_array_equal(far, want)
