"""The paper's pipeline (``ours``) on the toy scene: geometric negatives + retrieval remove a
ground-coloured obstacle, M_sem keeps flat grass out of the positives, the ablations change
what they should, and the pieces (M_sem rule, delta filter, T_geo normalisation) on their own."""

from __future__ import annotations

import numpy as np
import pytest

from tests import labeler_scene as scene
from tests.test_labelers import build
from trav.geometry import pixel_lookup
from trav.labelers.geometric import ours_point_scores


@pytest.fixture(scope="module")
def toy():
    seq, region = scene.sequence()
    return seq, seq[0], region


def run(toy, *overrides: str):
    seq, frame, region = toy
    sam = scene.ColourSAM()
    res = build("ours", overrides, segmenter=sam).label(seq, frame)
    return res, sam, region


def test_obstacle_that_looks_like_ground_is_labelled_0(toy):
    res, sam, region = run(toy)
    box, road, grass = region == 3, region == 1, region == 2
    assert res.dense[box].mean() < 0.05          # geometric negatives + retrieval
    assert res.dense[road].mean() > 0.95
    assert res.dense[grass].mean() < 0.05        # flat but different: not a positive
    # the max-score candidate would have kept the box: retrieval is what removed it
    cands, scores = res.debug["candidates"], res.debug["scores"]
    assert cands[int(np.argmax(scores))][box].mean() > 0.9
    assert int(res.debug["chosen"]) != int(np.argmax(scores))
    # negatives were prompted, and they lie on the box (or its foot), never on the footprint
    neg = res.debug["neg_prompts"]
    assert len(neg) == min(25, (res.sparse_labels == 0).sum())  # K = 25 (no dataset block)
    assert not pixel_lookup(res.debug["footprint"], neg).any()
    assert sam.image_passes == 1 and len(sam.calls) == 2  # one encoding, two prompt sets


def test_sparse_label_is_the_prompt_candidates(toy):
    res, _, region = run(toy)
    lab = res.sparse_labels
    assert (lab == 1).sum() > 50 and (lab == 0).sum() > 10
    reg = pixel_lookup(region, res.sparse_uv)
    assert (reg[lab == 1] == 1).mean() > 0.99    # positives: road only (no grass, no box)
    assert (reg[lab == 0] != 0).all()            # negatives: real surfaces, no sky
    assert (reg[lab == 0] == 3).mean() > 0.8     # mostly the box (the rest: its foot / edges)


def test_flat_grass_is_kept_out_of_the_positives_by_the_semantic_mask(toy):
    seq, frame, region = toy
    lab = build("ours")
    res = lab.label(seq, frame)
    sem = res.debug["sem_mask"]
    assert sem[region == 2].mean() < 0.05 and sem[region == 1].mean() > 0.7
    # the grass is geometrically as good as the road: only M_sem keeps it out
    from trav.labelers.common import future_trajectory, points_in_footprint_bev, project_scan

    traj = future_trajectory(seq, frame, lab.footprint)
    proj = project_scan(frame)
    t = ours_point_scores(frame.points, points_in_footprint_bev(frame, traj, h=1.0, r=0.5))["t_geo"]
    uv, tv = proj.uv[proj.valid], t[proj.valid]
    on_grass = (pixel_lookup(region, uv) == 2) & (frame.points[proj.valid, 2] < -0.95)
    assert (tv[on_grass] > 0.9).mean() > 0.95
    everything = np.ones_like(sem)
    p_pos, _ = lab.prompt_candidates(uv, tv, everything, res.debug["sam_fp_mask"], res.debug["footprint"])
    assert (pixel_lookup(region, p_pos) == 2).any()  # without M_sem grass points would be positives


def test_wo_rp_prompts_the_footprint_only(toy):
    res, sam, region = run(toy, "ablation=wo_rp")
    assert len(res.debug["neg_prompts"]) == 0
    assert len(sam.calls) == 1 and len(sam.calls[0][1]) == 0  # SAM never saw a negative
    assert pixel_lookup(res.debug["footprint"], res.debug["pos_prompts"]).all()
    # without negative prompts every candidate keeps the box: it ends up labelled 1
    assert res.dense[region == 3].mean() > 0.9
    full, _, _ = run(toy)
    assert len(res.sparse_labels) == len(full.sparse_labels)  # the sparse label is unchanged


def test_wo_rs_takes_the_highest_score(toy):
    res, _, region = run(toy, "ablation=wo_rs")
    assert int(res.debug["chosen"]) == int(np.argmax(res.debug["scores"]))
    assert len(res.debug["neg_prompts"]) > 0
    assert res.dense[region == 3].mean() > 0.9  # SAM's favourite keeps the box


def test_semantic_mask_rule():
    lab = build("ours")
    sim = np.zeros((10, 10), bool)
    sim[:, :5] = True                              # |M_DINO| = 50
    small = np.zeros_like(sim)
    small[:4, :5] = True                           # 20 <= 0.8 * 50: SAM over-segmented
    assert (lab.semantic_mask(small, sim) == sim).all()
    big = np.zeros_like(sim)
    big[:, 2:9] = True                             # 70 > 40: the intersection
    assert (lab.semantic_mask(big, sim) == (big & sim)).all()


def test_delta_filter_and_negative_region():
    lab = build("ours", ("labeler.reference_width=100", "labeler.delta_px=5",
                         "labeler.dilation_radius_px=10"))
    H, W = 40, 100
    sem = np.ones((H, W), bool)
    sam_fp = np.zeros((H, W), bool)
    sam_fp[20:, 20:60] = True
    fp = np.zeros((H, W), bool)
    fp[30:, 35:45] = True
    uv = np.array([[30, 25], [33, 25], [50, 25], [40, 35], [65, 25], [90, 25]], np.float32)
    t = np.array([1.0, 0.0, 1.0, 0.0, 0.0, np.nan])
    pos, neg = lab.prompt_candidates(uv, t, sem, sam_fp, fp)
    assert pos.tolist() == [[50, 25]]           # (30, 25) lies 3 px from a negative point
    assert neg.tolist() == [[33, 25], [65, 25]]  # (40, 35) is on the footprint; NaN is neither


def test_t_geo_is_normalised_by_the_weights():
    pts = scene.scan()
    in_fp = (np.abs(pts[:, 1]) < 0.5) & (pts[:, 0] < 5)
    a = ours_point_scores(pts, in_fp, c_step=0.05, w_step=1.0, w_slope=0.0)["t_geo"]
    b = ours_point_scores(pts, in_fp, c_step=0.05, w_step=0.5, w_slope=0.0)["t_geo"]
    fin = np.isfinite(a)
    assert np.allclose(a[fin], b[fin]) and np.nanmax(a) == pytest.approx(1.0)
    box = pts[:, 2] > -0.95
    assert np.nanmin(a[in_fp]) > 0.9
    # the per-point step (the default): a point of the box's rough top that is the lowest of
    # its block has no step, so a few box points score high; nearly all score below tau_neg
    assert np.mean(a[box] < 0.1) > 0.9 and np.mean(a[box] > 0.9) < 0.01
    blk = ours_point_scores(pts, in_fp, c_step=0.05, w_step=1.0, w_slope=0.0, step_rule="block")["t_geo"]
    assert np.nanmax(blk[box]) < 0.1  # the grid-level step flags every box point
    both = ours_point_scores(pts, in_fp)["t_geo"]  # RELLIS weights 0.5 + 0.5: still in [0, 1]
    assert np.nanmax(both) == pytest.approx(1.0) and np.nanmax(both[box]) < 0.9
