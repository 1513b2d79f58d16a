"""``ours`` end to end on the toy scene, each setting checked where it acts: the two SAM calls
(footprint prompts with no negatives, then the refined prompts), M_SAM as the first call's
best-scored candidate, and tau, the T_geo constants, occlusion and the similarity threshold
reaching the functions they configure."""

from __future__ import annotations

import numpy as np
import pytest

from tests import labeler_scene as scene
from trav.labelers.similarity import similarity_mask


def _noisy_sequence():
    """The toy scene with 2 cm of height noise: the footprint's step percentile is not 0."""
    pts = scene.scan().copy()
    pts[:, 2] += np.random.default_rng(0).normal(0, 0.02, len(pts))
    return scene.sequence(traj=scene.trajectory(rate=10.0), points=pts)[0]


@pytest.mark.parametrize("multimask", [True, False])
def test_two_sam_calls_and_m_sam_is_the_best_scored_first_candidate(multimask):
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    sam = scene.ColourSAM()
    res = scene.ours(sam, multimask=multimask).label(seq, seq[0])
    (mm0, n_neg0), (mm1, n_neg1) = sam.flags
    assert (mm0, n_neg0, mm1) == (multimask, 0, multimask) and n_neg1 > 0
    first = sam.results[0]
    np.testing.assert_array_equal(res.debug["sam_fp_mask"], first.masks[int(np.argmax(first.scores))])
    # the refined positive prompts are drawn from the positive candidates
    cand_pos = {tuple(p) for p in res.sparse_uv[res.sparse_labels == 1].tolist()}
    assert cand_pos and {tuple(p) for p in res.debug["pos_prompts"].tolist()} <= cand_pos
    assert res.sparse_labels.dtype == np.uint8


def test_without_refined_prompts_one_call_and_no_negative_prompts():
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    sam = scene.ColourSAM()
    res = scene.ours(sam, refined_prompts=False).label(seq, seq[0])
    assert len(sam.flags) == 1
    neg = res.debug["neg_prompts"]
    assert neg.shape == (0, 2) and neg.dtype == np.float32


def test_tau_and_the_t_geo_constants_reach_the_scores():
    seq = _noisy_sequence()
    base = scene.ours().label(seq, seq[0])
    low_tau = scene.ours(tau=30.0).label(seq, seq[0])
    assert float(low_tau.debug["b_step"]) < float(base.debug["b_step"])
    assert float(low_tau.debug["b_slope"]) < float(base.debug["b_slope"])
    sharp = scene.ours(c_step=0.02).label(seq, seq[0])   # the same baselines, other scores
    assert float(sharp.debug["b_step"]) == float(base.debug["b_step"])
    assert len(sharp.sparse_uv) != len(base.sparse_uv)


def test_occlusion_setting_reaches_the_projection():
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    with_occ = scene.ours().label(seq, seq[0])
    without = scene.ours(occlusion=False).label(seq, seq[0])
    assert len(without.sparse_uv) > 2 * len(with_occ.sparse_uv)  # points behind the box count too


def test_similarity_threshold_settings_reach_the_similarity_mask():
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    lab = scene.ours(sim_quantile=20.0, sim_margin=1.0)
    res = lab.label(seq, seq[0])
    frame = seq[0]
    _, want = similarity_mask(lab.features(frame.image), res.debug["footprint"], quantile=20.0, margin=1.0)
    np.testing.assert_array_equal(res.debug["sim_mask"], want)
    assert not np.array_equal(want, scene.ours().label(seq, seq[0]).debug["sim_mask"])
