"""The labeling rules of the paper (Sec. III-A) against values computed by hand, on data where a
plausible wrong rule gives a different answer:

* M_sem at its boundary ``|M_SAM| = lambda_a |M_DINO|`` (and one pixel either side), for
  several ``lambda_a``;
* the retrieval M* = argmin of the mean activation over the negative points (not the max,
  not the score), with activations written out by hand;
* T_geo's baseline b_g = the tau-th percentile *inside the BEV footprint*, on scans where the
  footprint's percentile differs from the whole scan's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trav.geometry import geometric_baseline
from trav.labelers.common import choose_candidate
from trav.labelers.geometric import ours_point_scores
from trav.labelers.ours import OursLabeler
from trav.vision.base import Candidates

# -- M_sem ---------------------------------------------------------------------------------


def _masks(n_sam: int) -> tuple[np.ndarray, np.ndarray]:
    """|M_DINO| = 50 (left half of a 10 x 10 image); M_SAM: ``n_sam`` pixels filled column by
    column from column 3, so it always reaches outside M_DINO (its AND differs from M_DINO)."""
    dino = np.zeros((10, 10), bool)
    dino[:, :5] = True
    sam = np.zeros(100, bool)
    order = np.argsort(((np.arange(100) % 10) - 3) % 10 * 10 + np.arange(100) // 10, kind="stable")
    sam[order[:n_sam]] = True
    return sam.reshape(10, 10), dino


@pytest.mark.parametrize("lambda_a", [0.5, 0.8, 1.0])
@pytest.mark.parametrize("delta", [-1, 0, 1])
def test_semantic_mask_at_its_boundary(lambda_a, delta):
    """"M_sem = M_DINO if |M_SAM| <= lambda_a |M_DINO|, else M_SAM & M_DINO": at the boundary
    (|M_SAM| = 25, 40, 50 px for |M_DINO| = 50) and one pixel either side."""
    n_sam = int(round(lambda_a * 50)) + delta
    sam, dino = _masks(n_sam)
    assert sam.sum() == n_sam and not ((sam & dino) == dino).all()
    lab = OursLabeler(segmenter=None, features=None, footprint=None, lambda_a=lambda_a)
    got = lab.semantic_mask(sam, dino)
    expect = dino if delta <= 0 else sam & dino  # "<=": the boundary itself falls back
    np.testing.assert_array_equal(got, expect)


def test_semantic_mask_default_lambda_a_is_the_papers():
    lab = OursLabeler(segmenter=None, features=None, footprint=None)
    sam, dino = _masks(41)    # 41 > 0.8 * 50 = 40: SAM is not over-segmented
    np.testing.assert_array_equal(lab.semantic_mask(sam, dino), sam & dino)
    sam, dino = _masks(40)
    np.testing.assert_array_equal(lab.semantic_mask(sam, dino), dino)


# -- retrieval -----------------------------------------------------------------------------

def _candidates(acts: np.ndarray, scores) -> tuple[Candidates, np.ndarray]:
    """Three candidates on a 4 x 6 image whose logits at the negative points (u, v) = (1, 0),
    (4, 2), (5, 3) are the rows of ``acts`` (and -9 elsewhere)."""
    neg = np.array([[1, 0], [4, 2], [5, 3]], np.float32)
    logits = np.full((len(acts), 4, 6), -9.0, np.float32)
    for j, (u, v) in enumerate(neg.astype(int)):
        logits[:, v, u] = acts[:, j]
    return Candidates(logits > 0, np.asarray(scores, np.float32), logits), neg


def test_retrieval_is_the_lowest_mean_activation_over_the_negatives():
    #                     negatives:  1     2     3    mean    max
    acts = np.array([[-1.0, -1.0, 5.0],     # 1.0     5
                     [0.5, 0.5, 0.5],       # 0.5     0.5   <- lowest max
                     [-3.0, -3.0, 4.0]])    # -0.667  4     <- lowest mean (the paper's M*)
    cand, neg = _candidates(acts, scores=[0.2, 0.9, 0.5])  # <- highest score: 1
    np.testing.assert_allclose(cand.mean_activation(neg), [1.0, 0.5, -2 / 3], rtol=1e-6)
    assert choose_candidate(cand, neg, "lowest_negative_activation") == 2
    assert choose_candidate(cand, neg, "highest_score") == 1  # w/o RS
    # no negative points: the highest score (nothing to suppress)
    assert choose_candidate(cand, np.zeros((0, 2), np.float32), "lowest_negative_activation") == 1


def test_mean_activation_takes_the_nearest_pixel_and_clips():
    acts = np.array([[1.0, 2.0, 3.0], [-1.0, 0.0, 7.0]])
    cand, _ = _candidates(acts, scores=[0.5, 0.5])
    # (1.4, -0.3) -> pixel (1, 0); (3.6, 2.4) -> (4, 2); (9.0, 8.0) -> clipped to (5, 3)
    uv = np.array([[1.4, -0.3], [3.6, 2.4], [9.0, 8.0]])
    np.testing.assert_allclose(cand.mean_activation(uv), [2.0, 2.0], rtol=1e-6)
    # the mean is over the points (a point listed twice counts twice)
    np.testing.assert_allclose(cand.mean_activation(uv[[0, 0, 2]]), [(1 + 1 + 3) / 3, (-1 - 1 + 7) / 3],
                               rtol=1e-6)


# -- T_geo's footprint baseline ------------------------------------------------------------

CELL = 0.2


def _grid(x0, x1, y0, y1):
    """Points 0.1 m apart, offset 0.05 m so none lies on a 0.2 m cell border."""
    x, y = np.meshgrid(np.arange(x0, x1, 0.1) + 0.05, np.arange(y0, y1, 0.1) + 0.05, indexing="ij")
    return x.ravel(), y.ravel()


def rough_patch_scan():
    """Flat ground (z = -1) with a rough patch (x 3-7 m, |y| < 1 m: a 0.2 m checkerboard of
    cells 6 cm high) and a 16 cm kerb (y > 0 for x 12-14 m). With the step taken over 3 x 3
    cells, every point whose block lies inside the patch has step 0.06 m exactly, the points
    of the two cell rows either side of the kerb edge 0.16 m, and most of the scan 0.
    Returns (points (N, 4), footprint (N,) bool: x 3.6-6.4 m, |y| < 0.6 m, inside the patch,
    kerb_edge (N,) bool: |y| < 0.2, x 12.4-13.6)."""
    x, y = _grid(0.0, 20.0, -8.0, 8.0)
    z = np.full(x.shape, -1.0)
    patch = (x > 3) & (x < 7) & (np.abs(y) < 1)
    checker = (np.floor(x / CELL) + np.floor(y / CELL)) % 2 == 1
    z[patch & checker] += 0.06
    kerb = (x > 12) & (x < 14) & (y > 0)
    z[kerb] += 0.16
    pts = np.stack([x, y, z, np.zeros_like(x)], 1).astype(np.float64)
    in_fp = (x > 3.6) & (x < 6.4) & (np.abs(y) < 0.6)
    kerb_edge = (np.abs(y) < 0.2) & (x > 12.4) & (x < 13.6)
    return pts, in_fp, kerb_edge


def test_step_baseline_is_the_footprints_percentile_not_the_scans():
    pts, in_fp, kerb_edge = rough_patch_scan()
    c = 0.05  # KITTI-360 / campus: step only
    out = ours_point_scores(pts, in_fp, tau=80, c_step=c, w_step=1.0, w_slope=0.0, cell=CELL)
    # the data tells the two rules apart: the scan's own 80th percentile is 0
    assert np.nanpercentile(out["step"], 80) == pytest.approx(0.0, abs=1e-9)
    assert out["b_step"] == pytest.approx(0.06, abs=1e-9)
    # T_geo = exp(-max(0, step - b) / c): the footprint's own roughness scores 1, ...
    assert np.allclose(out["t_geo"][in_fp], 1.0)
    # ... the kerb's edge exp(-(0.16 - 0.06) / 0.05) = exp(-2) (not exp(-0.16 / 0.05)), and
    # the ground at its foot 1 (the per-point step: its own height above its block's lowest)
    on_kerb = kerb_edge & (pts[:, 1] > 0)
    np.testing.assert_allclose(out["t_geo"][on_kerb], math.exp(-2.0), rtol=1e-6)
    np.testing.assert_allclose(out["t_geo"][kerb_edge & ~on_kerb], 1.0)
    assert geometric_baseline(out["step"], in_fp, 80) == pytest.approx(0.06, abs=1e-9)


def test_baseline_is_the_tau_percentile_of_the_footprint_values():
    """b_g over the (finite) footprint values only, by hand: footprint values 0..9 (and a NaN)
    -> 80th percentile 7.2 (linear interpolation); tau = 50 -> 4.5."""
    values = np.array([9, 0, 8, 1, 7, 2, 6, 3, 5, 4, np.nan, 100, 100, 100], float)
    in_fp = np.array([True] * 11 + [False] * 3)
    assert geometric_baseline(values, in_fp, 80) == pytest.approx(7.2)
    assert geometric_baseline(values, in_fp, 50) == pytest.approx(4.5)
    assert geometric_baseline(values, np.zeros(14, bool), 80) == 0.0  # empty footprint


def test_slope_baseline_on_a_ramp_footprint():
    """The footprint lies on a 10 degree ramp (x 3-9 m, |y| < 2 m), the rest of the scan is
    level: b_slope = 10 degrees; the scan's 80th percentile is 0; a ramp point scores 1."""
    x, y = _grid(0.0, 20.0, -8.0, 8.0)
    ramp = (x > 3) & (x < 9) & (np.abs(y) < 2)
    z = np.where(ramp, -1.0 + math.tan(math.radians(10)) * (x - 3), -1.0)
    pts = np.stack([x, y, z], 1)
    in_fp = (x > 4) & (x < 8) & (np.abs(y) < 1)
    out = ours_point_scores(pts, in_fp, tau=80, cell=CELL)  # RELLIS-3D weights 0.5 / 0.5
    assert np.nanpercentile(out["slope"], 80) == pytest.approx(0.0, abs=1e-6)
    assert out["b_slope"] == pytest.approx(math.radians(10), abs=1e-6)
    # on the ramp the step is the ramp's own rise over a 3-cell block; it is the baseline too
    assert np.allclose(out["t_geo"][in_fp], 1.0)
