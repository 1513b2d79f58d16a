"""Farthest point sampling by hand: one sample is the start; the default start is the point
nearest the per-axis centroid; integer (even uint8) coordinates give the same samples as
floats; a start past the end is an ``IndexError`` that names it."""

from __future__ import annotations

import numpy as np
import pytest

from trav.geometry.sampling import farthest_point_sampling as fps


def test_one_sample_is_the_start():
    pts = np.array([[0.0, 0.0], [5.0, 0.0], [1.0, 1.0]])
    assert fps(pts, 1).tolist() == [2]  # nearest the centroid (2, 1/3)
    assert fps(pts, 1, start=1).tolist() == [1]
    assert fps(pts, 0).tolist() == [] and fps(pts, -1).tolist() == []


def test_default_start_is_nearest_the_per_axis_centroid():
    # centroid (1, 10): nearest is (1, 9) (index 2); the mean of all six numbers (5.5) would
    # pick (5, 5) (index 3)
    pts = np.array([[0.0, 0.0], [-3.0, 26.0], [1.0, 9.0], [5.0, 5.0]])
    assert pts.mean(axis=0).tolist() == [0.75, 10.0]
    assert fps(pts, 1).tolist() == [2]
    # then the farthest from (1, 9): (-3, 26) at 17.5; then from both: (0, 0) at 9.05 vs (5, 5) at 5.66
    assert fps(pts, 4).tolist() == [2, 1, 0, 3]


def test_integer_coordinates_sample_like_floats():
    rng = np.random.default_rng(3)
    pts = rng.integers(0, 256, size=(40, 2))
    want = fps(pts.astype(np.float64), 8)
    for dtype in (np.uint8, np.int16, np.int64):
        np.testing.assert_array_equal(fps(pts.astype(dtype), 8), want)


@pytest.mark.parametrize("start", [3, 7, -1])
def test_a_start_out_of_range_names_it(start: int):
    pts = np.zeros((3, 2))
    with pytest.raises(IndexError, match=f"start={start} out of range for 3 points"):
        fps(pts, 2, start=start)
