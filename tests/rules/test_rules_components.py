"""Rules checked by hand for mutation survivors found after the first run (issue 14): the
connected components, the footprint prototype and the similarity threshold, and how ``ours``
hands its settings and candidates on. (New tests for survivors go here: this file is in
mutmut's test selection, and adding to it resets only the results of the functions it
reaches.)"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from trav.labelers.similarity import (
    components_touching,
    footprint_prototype,
    similarity_map,
    similarity_mask,
)


def test_components_touching_keeps_the_8_connected_parts_that_share_a_seed_pixel():
    m = np.zeros((6, 8), bool)
    m[0:2, 0:2] = True          # A: touches the seed
    m[2, 2] = True              # joined to A diagonally (8-connectivity)
    m[4:6, 5:8] = True          # B: no seed pixel
    seed = np.zeros_like(m)
    seed[0, 0] = True
    seed[3, 3] = True           # a seed pixel on background selects nothing
    out = components_touching(m, seed)
    want = np.zeros_like(m)
    want[0:2, 0:2] = True
    want[2, 2] = True
    np.testing.assert_array_equal(out, want)
    assert out.dtype == bool
    # an empty mask stays empty (and bool); one component without a seed pixel gives nothing
    empty = components_touching(np.zeros((3, 3), bool), np.ones((3, 3), bool))
    assert empty.dtype == bool and not empty.any()
    one = np.zeros((4, 4), bool)
    one[1:3, 1:3] = True
    corner = np.zeros((4, 4), bool)
    corner[0, 3] = True
    assert not components_touching(one, corner).any()
    assert not components_touching(m, np.zeros_like(m)).any()
    # a 0/1 (uint8) seed is read as a mask, not as indices
    np.testing.assert_array_equal(components_touching(m, seed.astype(np.uint8)), want)


# -- the footprint prototype and the similarity mask --------------------------------------

# four cells (2 x 2) of unit 2-D features at angles 0, 90, 45 and -90 degrees
ANGLES = np.radians([[0.0, 90.0], [45.0, -90.0]])


def _feats(scale: float = 3.0) -> torch.Tensor:
    """(2, 2, 2) features, not unit length (the prototype normalises them)."""
    return torch.tensor(np.stack([np.cos(ANGLES), np.sin(ANGLES)]) * scale, dtype=torch.float32)


def _unit(deg_list):
    v = np.mean([[math.cos(math.radians(a)), math.sin(math.radians(a))] for a in deg_list], axis=0)
    return v / np.linalg.norm(v)


def test_prototype_cells_are_those_at_least_half_covered_by_area():
    """A 6 x 6 image over 2 x 2 cells of 3 x 3 pixels. Cell (0, 0) fully covered, cell (0, 1)
    5/9 (its centre pixel left out), cell (1, 0) 2/9 (its centre pixel in): by area, the
    prototype is the mean of cells (0, 0) and (0, 1) (angles 0 and 90 degrees); a resize that
    samples cell centres would pick (0, 0) and (1, 0) instead."""
    fp = np.zeros((6, 6), bool)
    fp[0:3, 0:3] = True
    fp[0, 3:6] = True
    fp[1, 3] = True
    fp[2, 3] = True          # cell (0, 1): 5 pixels, not its centre (1, 4)
    fp[4, 1] = fp[4, 0] = True  # cell (1, 0): 2 pixels, its centre (4, 1) among them
    proto = footprint_prototype(_feats(), fp)
    assert proto.dtype == torch.float32 and proto.shape == (2,)
    np.testing.assert_allclose(proto.numpy(), _unit([0.0, 90.0]), atol=1e-6)
    # min_cover 0.6: only the fully covered cell
    np.testing.assert_allclose(footprint_prototype(_feats(), fp, min_cover=0.6).numpy(), _unit([0.0]), atol=1e-6)
    # exactly half covered counts (>=): 2 x 2 cells of 2 x 2 pixels, cell (1, 1) half covered
    fp4 = np.zeros((4, 4), bool)
    fp4[2, 2:4] = True
    np.testing.assert_allclose(footprint_prototype(_feats(), fp4).numpy(), _unit([-90.0]), atol=1e-6)


def test_prototype_falls_back_to_the_most_covered_cells_then_to_all():
    fp = np.zeros((6, 6), bool)
    fp[0, 0:2] = True        # cell (0, 0): 2/9
    fp[5, 5] = True          # cell (1, 1): 1/9
    np.testing.assert_allclose(footprint_prototype(_feats(), fp).numpy(), _unit([0.0]), atol=1e-6)
    fp[3, 3] = True          # cell (1, 1): 2/9 too: both most covered cells
    np.testing.assert_allclose(footprint_prototype(_feats(), fp).numpy(), _unit([0.0, -90.0]), atol=1e-6)
    none = footprint_prototype(_feats(), np.zeros((6, 6), bool))   # no footprint: every cell
    np.testing.assert_allclose(none.numpy(), _unit([0.0, 90.0, 45.0, -90.0]), atol=1e-6)


def _row_feats(angles_deg) -> torch.Tensor:
    """(2, 1, N) unit features at these angles: at image size 1 x N the map is the cosine
    similarity itself (no resampling)."""
    a = np.radians(np.asarray(angles_deg, float))
    return torch.tensor(np.stack([np.cos(a), np.sin(a)])[:, None, :], dtype=torch.float32)


# footprint = pixels 0-3 at +-10 and +-20 degrees (prototype along 0 degrees)
ROW = [10.0, -10.0, 20.0, -20.0, 5.0, 15.0, 25.0, 60.0, 3.0]
FP = np.array([1, 1, 1, 1, 0, 0, 0, 0, 0], bool)


def test_similarity_threshold_is_the_footprints_percentile_times_the_margin():
    feats = _row_feats(ROW)
    sim = similarity_map(feats, FP[None])
    np.testing.assert_allclose(sim[0], np.cos(np.radians(ROW)), atol=1e-6)
    # quantile 0, margin 1: the least similar footprint pixel (cos 20) is exactly the threshold
    _, m = similarity_mask(feats, FP[None], quantile=0.0, margin=1.0)
    np.testing.assert_array_equal(m[0], [1, 1, 1, 1, 1, 1, 0, 0, 0])  # 25 and 60 degrees out; 3 cut off
    # margin 0.5 lowers the threshold below cos 60 = 0.5 * 1 ... : pixel 7 joins, and pixel 8
    _, m = similarity_mask(feats, FP[None], quantile=0.0, margin=0.5)
    assert m.all()
    # the connected rule: pixel 8 (3 degrees) is similar but cut off by pixel 7 (60 degrees)
    _, m = similarity_mask(feats, FP[None], quantile=0.0, margin=1.0, connected=False)
    np.testing.assert_array_equal(m[0], [1, 1, 1, 1, 1, 1, 0, 0, 1])


def test_similarity_mask_defaults_are_quantile_1_margin_0_6_min_cover_0_5():
    rng = np.random.default_rng(0)
    feats = torch.tensor(rng.normal(size=(4, 6, 8)), dtype=torch.float32)
    fp = np.zeros((24, 32), bool)
    fp[14:, 10:22] = True
    fp[12, 4] = True
    got = similarity_mask(feats, fp)
    ref = similarity_mask(feats, fp, quantile=1.0, margin=0.6, min_cover=0.5)
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_array_equal(a, b)
    # each default matters on these features
    for kw in ({"quantile": 2.0}, {"margin": 0.65}, {"min_cover": 0.9}):
        other = similarity_mask(feats, fp, **kw)
        assert not (np.array_equal(other[0], got[0]) and np.array_equal(other[1], got[1])), kw
    # a 0/1 footprint is a mask, not indices
    for a, b in zip(similarity_mask(feats, fp.astype(np.uint8)), got, strict=True):
        np.testing.assert_array_equal(a, b)


def test_similarity_mask_without_footprint_is_empty():
    feats = _row_feats(ROW)
    sim, m = similarity_mask(feats, np.zeros((1, len(ROW)), bool))
    assert sim.shape == (1, len(ROW)) and not m.any()   # (no percentile of no pixel is taken)


# -- ours: where its settings and candidates go ------------------------------------------


def _distinct_sam():
    """ColourSAM whose candidates always differ (one marker pixel each), with scores that make
    the last but one the best."""
    from tests import labeler_scene as scene
    from trav.vision.base import Candidates

    class DistinctSAM(scene.ColourSAM):
        def _predict(self, pos, neg, multimask):
            out = super()._predict(pos, neg, multimask)
            masks, logits = out.masks.copy(), out.logits.copy()
            masks[:, 0, :] = False
            logits[:, 0, :] = -1.0
            for k in range(len(masks)):
                masks[k, 0, k] = True
                logits[k, 0, k] = 1.0
            scores = np.linspace(0.2, 0.6, len(masks)).astype(np.float32)
            if len(masks) > 1:
                scores[-2] = 0.95
            return Candidates(masks, scores, logits)

    return DistinctSAM()


def test_m_sam_is_the_best_scored_candidate_of_the_footprint_call():
    from tests import labeler_scene as scene

    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    sam = _distinct_sam()
    res = scene.ours(sam).label(seq, seq[0])
    m = res.debug["sam_fp_mask"]
    assert m[0, 1] and not m[0, 0] and not m[0, 2]   # candidate 1 of 3 (score 0.95)


def test_ours_hands_the_similarity_settings_to_similarity_mask(monkeypatch):
    from tests import labeler_scene as scene
    from trav.labelers import ours as ours_mod

    seen = {}
    real = ours_mod.similarity_mask

    def spy(feats, fp, **kw):
        seen.update(kw)
        return real(feats, fp, **kw)

    monkeypatch.setattr(ours_mod, "similarity_mask", spy)
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    scene.ours(scene.ColourSAM(), sim_quantile=20.0, sim_margin=0.7).label(seq, seq[0])
    assert seen == {"quantile": 20.0, "margin": 0.7}


def test_without_positive_candidates_the_refined_call_keeps_the_footprint_prompts():
    from tests import labeler_scene as scene

    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    sam = scene.ColourSAM()
    res = scene.ours(sam, tau_pos=1.5).label(seq, seq[0])   # no T_geo above 1.5: no positive
    assert (res.sparse_labels == 1).sum() == 0 and (res.sparse_labels == 0).sum() > 0
    (pos0, _), (pos1, neg1) = sam.calls
    np.testing.assert_array_equal(pos1, pos0)
    assert len(neg1) > 0
    np.testing.assert_array_equal(res.debug["pos_prompts"], pos0)


def test_ralcf_point_scores_reads_a_0_1_footprint_as_a_mask():
    from trav.labelers.geometric import ralcf_point_scores

    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-6, 6, 2000), rng.uniform(-6, 6, 2000), rng.normal(-1, 0.05, 2000)])
    fp = (np.abs(pts[:, 1]) < 0.6) & (pts[:, 0] > 0)
    fut = np.tile(np.eye(4), (4, 1, 1))
    fut[:, 0, 3] = np.arange(4.0)
    a = ralcf_point_scores(pts, fp, fut, np.eye(4), h=1.0)
    b = ralcf_point_scores(pts, fp.astype(np.uint8), fut, np.eye(4), h=1.0)
    np.testing.assert_array_equal(a, b)


def test_similarity_map_default_min_cover_is_one_half():
    fp = np.zeros((6, 6), bool)
    fp[0:3, 0:3] = True      # cell (0, 0) fully covered
    fp[0:2, 3:6] = True      # cell (0, 1) 6/9 covered: a prototype cell at 0.5, not at 0.7
    a = similarity_map(_feats(), fp)
    np.testing.assert_array_equal(a, similarity_map(_feats(), fp, min_cover=0.5))
    assert not np.array_equal(a, similarity_map(_feats(), fp, min_cover=0.7))


# -- disk_dilate: OpenCV's elliptic kernel up to 32 px, an exact Euclidean disc beyond ------


def _dot(H=101, W=101, y=50, x=50):
    m = np.zeros((H, W), bool)
    m[y, x] = True
    return m


def test_disk_dilate_small_radius_is_the_elliptic_kernel():
    import cv2

    from trav.labelers.common import disk_dilate

    out = disk_dilate(_dot(11, 11, 5, 5), 2.6)   # rounds to 3: a 7 x 7 ellipse around (5, 5)
    want = np.zeros((11, 11), bool)
    want[2:9, 2:9] = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7)).astype(bool)
    np.testing.assert_array_equal(out, want)
    assert out.dtype == bool
    np.testing.assert_array_equal(disk_dilate(_dot(11, 11, 5, 5), 0.4), _dot(11, 11, 5, 5))  # rounds to 0


def test_disk_dilate_at_the_kernel_limit_and_beyond():
    import cv2

    from trav.labelers.common import DILATE_KERNEL_MAX_RADIUS, disk_dilate

    r = DILATE_KERNEL_MAX_RADIUS
    assert r == 32
    yy, xx = np.mgrid[0:101, 0:101]
    disc = lambda rad: (yy - 50) ** 2 + (xx - 50) ** 2 <= rad * rad  # noqa: E731
    kernel = cv2.dilate(_dot().astype(np.uint8),
                        cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))).astype(bool)
    assert not np.array_equal(kernel, disc(r))          # the two differ on the rim ...
    np.testing.assert_array_equal(disk_dilate(_dot(), r), kernel)   # ... and 32 px is still the kernel
    np.testing.assert_array_equal(disk_dilate(_dot(), 40), disc(40))  # exact Euclidean disc
    empty = disk_dilate(np.zeros((20, 20), bool), 40)
    assert empty.dtype == bool and not empty.any()


def test_choose_candidate_refuses_an_unknown_retrieval():
    import pytest

    from trav.labelers.common import choose_candidate
    from trav.vision.base import Candidates

    c = Candidates(np.zeros((2, 4, 4), bool), np.array([0.1, 0.9], np.float32), np.zeros((2, 4, 4), np.float32))
    assert choose_candidate(c, np.zeros((0, 2)), "highest_score") == 1
    with pytest.raises(ValueError, match="retrieval must be lowest_negative_activation or highest_score, got 'max'"):
        choose_candidate(c, np.zeros((0, 2)), "max")


# -- common: the BEV footprint's own grid, the scan projection, prompts --------------------


def _ground_grid() -> np.ndarray:
    """Flat ground 1 m below the LiDAR, a point every 5 cm over x in [-1, 11], y in [-2, 2]."""
    x, y = np.meshgrid(np.arange(-1.0, 11.0, 0.05), np.arange(-2.0, 2.0, 0.05))
    n = x.size
    return np.column_stack([x.ravel(), y.ravel(), np.full(n, -1.0), np.zeros(n)]).astype(np.float32)


def test_points_in_footprint_bev_follows_the_trajectory_on_its_own_fine_grid():
    """The robot drives 10 m along x at 1 m/s (the next 100 poses at 10 Hz), disc radius 0.5 m:
    points well inside the swept strip are in, points 0.2 m beyond its edge or its ends out."""
    from tests import labeler_scene as scene
    from trav.labelers.common import future_trajectory, points_in_footprint_bev

    pts = _ground_grid()
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0), points=pts)
    frame = seq[0]
    traj = future_trajectory(seq, frame, scene.footprint())
    end = float(traj.poses[-1, 0, 3])
    assert end == pytest.approx(10.0)
    got = points_in_footprint_bev(frame, traj, h=1.0, r=0.5)
    x, y = pts[:, 0].astype(float), pts[:, 1].astype(float)
    d = np.hypot(np.clip(x, 0.0, end) - x, y)      # distance to the driven segment
    inside, outside = d < 0.5 - 0.12, d > 0.5 + 0.2
    assert inside.sum() > 1000 and got[inside].all()
    assert not got[outside].any()
    assert got[(x > 0) & (x < 0.3) & (np.abs(y) < 0.2)].all() and got[(x > end - 0.3) & (x < end) & (np.abs(y) < 0.2)].all()


def test_project_scan_defaults_radius_ego_mask_and_skip():
    from tests import labeler_scene as scene
    from trav.geometry.projection import project_points
    from trav.labelers.base import SkipFrame
    from trav.labelers.common import project_scan

    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    frame = seq[0]
    ref = {r: project_points(frame.points, frame.calib, occlusion=True, occlusion_radius=r).valid for r in (2, 5)}
    np.testing.assert_array_equal(project_scan(frame).valid, ref[2])          # occlusion on, radius 2
    np.testing.assert_array_equal(project_scan(frame, occlusion_radius=5).valid, ref[5])
    assert not np.array_equal(ref[2], ref[5])
    assert project_scan(frame, occlusion=False).valid.sum() > ref[2].sum()
    # the ego mask: its lower-left quarter (not symmetric in u and v) hides the points there
    H, W = frame.image.shape[:2]
    ego = np.zeros((H, W), bool)
    ego[H // 2:, : W // 3] = True
    frame.ego_mask = ego
    proj = project_scan(frame)
    px = proj.pixels
    hidden = ref[2].copy()
    idx = np.flatnonzero(hidden)
    hidden[idx[ego[px[idx, 1], px[idx, 0]]]] = False
    np.testing.assert_array_equal(proj.valid, hidden)
    assert hidden.sum() < ref[2].sum()
    frame.ego_mask = None
    frame.points = frame.points.copy()
    frame.points[:, 0] = -np.abs(frame.points[:, 0]) - 1.0   # everything behind the camera
    with pytest.raises(SkipFrame, match="^no points in view$"):
        project_scan(frame)


def test_mask_pixels_are_u_v_float32():
    from trav.labelers.common import mask_pixels

    m = np.zeros((3, 4), bool)
    m[2, 1] = m[0, 3] = True
    uv = mask_pixels(m)
    assert uv.dtype == np.float32
    np.testing.assert_array_equal(uv, [[3, 0], [1, 2]])


def test_fps_prompts_subsample_large_sets_with_a_stride():
    from trav.geometry.sampling import farthest_point_sampling
    from trav.labelers.common import fps_prompts

    rng = np.random.default_rng(0)
    uv = rng.uniform(0, 500, (20001, 2))
    out = fps_prompts(uv, 5)     # 20001 > 20000 points: every second one goes into FPS
    sub = uv.astype(np.float32)[::2]
    np.testing.assert_array_equal(out, sub[farthest_point_sampling(sub, 5)])
    assert out.dtype == np.float32 and out.shape == (5, 2)
    small = fps_prompts(uv[:300], 7, max_candidates=100)   # stride 3
    s3 = uv[:300].astype(np.float32)[::3]
    np.testing.assert_array_equal(small, s3[farthest_point_sampling(s3, 7)])


def test_components_touching_reads_a_uint8_seed_as_a_mask_not_as_row_indices():
    m = np.zeros((6, 8), bool)
    m[0:2, 5:8] = True        # component C in rows 0-1 (what indices 0 / 1 would pick)
    m[4:6, 0:3] = True        # component D, holding the seed
    seed = np.zeros((6, 8), np.uint8)
    seed[5, 1] = 1
    want = np.zeros_like(m)
    want[4:6, 0:3] = True
    np.testing.assert_array_equal(components_touching(m, seed), want)


def test_prototype_normalises_each_cell_before_the_mean():
    """Cells of unequal length: a long vector must not outweigh a short one."""
    feats = torch.tensor([[[10.0, 0.0]], [[0.0, 1.0]]])   # (C=2, h=1, w=2): cell 0 along x (x10), cell 1 along y
    proto = footprint_prototype(feats, np.ones((2, 4), bool))
    np.testing.assert_allclose(proto.numpy(), _unit([0.0, 90.0]), atol=1e-6)
