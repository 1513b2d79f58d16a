"""RALCF's point-score interpolation (:func:`trav.labelers.ralcf.interpolate_scores`) on
point sets small enough to work out by hand: which points count (finite score and finite
pixel), the 3-point minimum, the float32 result and the NaN outside the points' hull."""

from __future__ import annotations

import numpy as np

from trav.labelers.ralcf import interpolate_scores


def test_three_points_are_enough_and_give_a_plane():
    """A triangle (0, 10), (10, 10), (0, 20) with scores 0, 0.5, 1 (s = u / 20 + (v - 10) / 10):
    the topmost row where it reaches 1 is v = 20, so every row above it is NaN, and on row 20
    only the vertex (0, 20) lies in the triangle."""
    uv = np.array([[0.0, 10.0], [10.0, 10.0], [0.0, 20.0]], np.float32)
    out = interpolate_scores(uv, np.array([0.0, 0.5, 1.0]), (21, 21))
    assert out.shape == (21, 21) and out.dtype == np.float32
    assert np.isnan(out[:20]).all()
    assert out[20, 0] == np.float32(1.0) and np.isnan(out[20, 1:]).all()


def test_the_plane_itself_under_a_1_at_the_top():
    """Scores 1 at the top edge: nothing is cut and the inside equals the plane by hand."""
    uv = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]], np.float32)
    out = interpolate_scores(uv, np.array([1.0, 1.0, 0.0]), (12, 12))
    assert out.dtype == np.float32
    v, u = np.mgrid[0:12, 0:12]
    inside = u + v <= 10
    np.testing.assert_allclose(out[inside], (1.0 - v / 10.0)[inside], atol=1e-6)
    assert np.isnan(out[~inside]).all()


def test_fewer_than_three_usable_points_give_all_nan():
    uv = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]], np.float32)
    val = np.array([1.0, 1.0, np.nan, np.nan])
    out = interpolate_scores(uv, val, (12, 12))
    assert out.dtype == np.float32 and np.isnan(out).all()


def test_points_with_a_nan_score_or_a_nan_pixel_are_dropped_not_the_rest():
    """The square's 4 corners at scores 1 1 0 0 (top to bottom), plus a 5th point in its middle
    whose score is NaN and a 6th whose pixel is NaN: the result is the 4-corner ramp, as if
    neither were there."""
    uv = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0], [5.0, 5.0], [np.nan, 3.0]],
                  np.float32)
    val = np.array([1.0, 1.0, 0.0, 0.0, np.nan, 0.3])
    out = interpolate_scores(uv, val, (11, 11))
    np.testing.assert_allclose(out, interpolate_scores(uv[:4], val[:4], (11, 11)), atol=1e-6)
    np.testing.assert_allclose(out[:, 5], 1.0 - np.arange(11) / 10.0, atol=1e-6)


def test_fuse_mean_is_float32_with_nan_where_neither_is_finite():
    """float32 in, float32 out (the mean of float32 maps divided by an int count would be
    float64): 0.25 and 0.5 -> 0.375; one finite value -> itself; none -> NaN."""
    from trav.labelers.ralcf import fuse_mean

    a = np.array([[0.25, np.nan, np.nan]], np.float32)
    b = np.array([[0.5, 0.7, np.nan]], np.float32)
    f = fuse_mean(a, b)
    assert f.dtype == np.float32 and f.shape == (1, 3)
    np.testing.assert_array_equal(f[0, :2], np.array([0.375, 0.7], np.float32))
    assert np.isnan(f[0, 2])
