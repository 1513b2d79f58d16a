"""The footprint-similarity rules (trav/labelers/similarity.py) against values worked out by
hand: RALCF's camera score, the prototype, the similarity threshold, the connected components."""

from __future__ import annotations

import math

import numpy as np

from trav.labelers.similarity import ralcf_camera_score


def test_ralcf_camera_score_by_hand():
    """s / max s = 0.25, 0.5, 1 -> exp(-((1 - s) / 0.5)^2) = exp(-2.25), exp(-1), 1."""
    sim = np.array([[0.2, 0.4, 0.8]], np.float32)
    out = ralcf_camera_score(sim)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, [[math.exp(-2.25), math.exp(-1.0), 1.0]], rtol=1e-6)
    np.testing.assert_allclose(ralcf_camera_score(sim, std=0.25), [[math.exp(-9.0), math.exp(-4.0), 1.0]],
                               rtol=1e-6)
    # all-zero or negative similarity: the max is floored at 1e-6, no division by 0
    neg = ralcf_camera_score(np.array([[-0.5, 0.0]], np.float32))
    np.testing.assert_allclose(neg, np.exp(-(((1.0 - np.array([[-0.5, 0.0]]) / 1e-6) / 0.5) ** 2)), rtol=1e-6)
    small = ralcf_camera_score(np.array([[0.5e-6, 1e-6]], np.float32))
    np.testing.assert_allclose(small, [[math.exp(-1.0), 1.0]], rtol=1e-5)
