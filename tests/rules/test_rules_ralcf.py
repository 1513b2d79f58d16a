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


# -- where RalcfLabeler's settings go ------------------------------------------------------

SETTINGS = {"camera_std": 0.7, "height_std": 0.2, "gradient_std": 0.08, "tau": 60.0, "num_prompts": 9,
            "crf_iters": 2, "crf_pos_w": 2.0, "crf_pos_xy_std": 7.0, "crf_bi_w": 5.0,
            "crf_bi_xy_std": 30.0, "crf_bi_rgb_std": 4.0, "crf_backend": "torch",
            "reference_width": 384, "min_travel": 0.4, "min_footprint_px": 15, "occlusion": False,
            "step_cell": 0.25, "step_neighbourhood": 2, "max_range": 60.0}


def _spy(monkeypatch, module, name, seen, result=None):
    real = getattr(module, name)

    def spy(*args, **kw):
        out = real(*args, **kw)
        seen[name] = (args, kw, out)
        return result(out) if result else out

    monkeypatch.setattr(module, name, spy)


def test_ralcf_hands_each_setting_to_its_step(monkeypatch):
    """Every setting, at a value other than its default, reaches the function that uses it
    (the camera score, left undefined in the top rows, makes the fused label NaN there);
    the footprint's BEV points and the calibration's T_base_lidar reach the point scores; the
    CRF's pixel widths are scaled by W / reference_width (192 / 384 = 0.5) and get the fused
    label with NaN as 0; the label is CRF posterior > 0.5 strictly (a posterior of exactly 0.5,
    planted here, is not traversable)."""
    from tests import labeler_scene as scene
    from trav.labelers import ralcf as mod

    seen = {}
    for name in ("future_trajectory", "footprint_in_image", "project_scan",
                 "points_in_footprint_bev", "ralcf_point_scores"):
        _spy(monkeypatch, mod, name, seen)

    def sky_undefined(camera):  # no camera score in the top rows, where the LiDAR has none
        camera = camera.copy()
        camera[:5] = np.nan
        camera[5:8] = 0.5  # and exactly 0.5 below them: not over 0.5
        return camera

    _spy(monkeypatch, mod, "ralcf_camera_score", seen, result=sky_undefined)

    def half(post):
        post = post.copy()
        post[:10] = 0.5
        return post

    _spy(monkeypatch, mod, "dense_crf", seen, result=half)
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    frame = seq[0]
    res = mod.RalcfLabeler(features=scene.ColourFeatures(), footprint=scene.footprint(), **SETTINGS).label(seq, frame)

    assert seen["future_trajectory"][1] == {"min_travel": 0.4}
    assert seen["footprint_in_image"][1]["min_pixels"] == 15
    assert seen["project_scan"][1] == {"occlusion": False}
    args, kw, _ = seen["ralcf_camera_score"]
    assert args[1:] == (0.7,) and kw == {}
    args, kw, _ = seen["ralcf_point_scores"]
    assert args[1] is seen["points_in_footprint_bev"][2]
    assert kw["T_base_lidar"] is frame.calib.T_base_lidar
    assert {k: kw[k] for k in ("height_std", "gradient_std", "tau", "cell", "neighbourhood", "max_range")} == {
        "height_std": 0.2, "gradient_std": 0.08, "tau": 60.0, "cell": 0.25, "neighbourhood": 2, "max_range": 60.0}
    (image, prob), kw, post = seen["dense_crf"]
    assert image is frame.image
    np.testing.assert_array_equal(prob, np.nan_to_num(res.debug["fused"], nan=0.0))
    assert np.isnan(res.debug["fused"]).any()  # the NaN -> 0 rule was exercised
    assert kw == {"n_iter": 2, "pos_w": 2.0, "pos_xy_std": 3.5, "bi_w": 5.0, "bi_xy_std": 15.0,
                  "bi_rgb_std": 4.0, "backend": "torch"}
    planted = half(post)
    np.testing.assert_array_equal(res.dense, (planted > 0.5).astype(np.uint8))
    assert (planted == 0.5).any() and (res.dense[:10] == 0).all()
    assert len(res.debug["pos_prompts"]) == 9
    fused = res.debug["fused"]
    assert (fused[5:8] == 0.5).all()
    np.testing.assert_array_equal(res.debug["candidates"][0], np.nan_to_num(fused, nan=0.0) > 0.5)


def test_ralcf_debug_maps_have_their_documented_types():
    """The debug maps as :class:`~trav.labelers.base.LabelResult` documents them: no negative
    prompts, an empty (0, 2) float32 array; the two candidates are the fused label (NaN read as
    0) over 0.5 strictly and the CRF's label, the CRF's chosen."""
    from tests import labeler_scene as scene
    from trav.labelers.ralcf import RalcfLabeler

    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    res = RalcfLabeler(features=scene.ColourFeatures(), footprint=scene.footprint(), crf_backend="torch",
                       crf_iters=2).label(seq, seq[0])
    d = res.debug
    assert d["neg_prompts"].shape == (0, 2) and d["neg_prompts"].dtype == np.float32
    assert d["pos_prompts"].shape == (25, 2)
    fused = np.nan_to_num(d["fused"], nan=0.0)
    assert d["candidates"].dtype == bool and d["candidates"].shape == (2, *res.dense.shape)
    np.testing.assert_array_equal(d["candidates"][0], fused > 0.5)
    np.testing.assert_array_equal(d["candidates"][1], res.dense == 1)
    assert int(d["chosen"]) == 1


def test_ralcf_defaults_are_its_conf_values():
    """conf/labeler/ralcf.yaml's numbers are RALCF's own; the constructor's defaults are the
    same (the CRF's and the step grid's settings live in the ``crf`` and ``step`` dicts, which
    the generic check in test_rules_built_defaults.py cannot see)."""
    import yaml

    from tests import labeler_scene as scene
    from tests.conftest import REPO
    from tests.rules.test_rules_defaults import _literal as fallback
    from trav.labelers.ralcf import RalcfLabeler

    cfg = yaml.safe_load((REPO / "conf" / "labeler" / "ralcf.yaml").read_text())
    lab = RalcfLabeler(features=scene.ColourFeatures(), footprint=scene.footprint())
    assert lab.crf == {"n_iter": cfg["crf_iters"], "pos_w": cfg["crf_pos_w"], "pos_xy_std": cfg["crf_pos_xy_std"],
                       "bi_w": cfg["crf_bi_w"], "bi_xy_std": cfg["crf_bi_xy_std"],
                       "bi_rgb_std": cfg["crf_bi_rgb_std"], "backend": cfg["crf_backend"]}
    assert lab.step == {"cell": cfg["step_cell"], "neighbourhood": cfg["step_neighbourhood"],
                        "max_range": cfg["max_range"]}
    assert lab.num_prompts == fallback(cfg["num_prompts"]) == 25
    assert (lab.camera_std, lab.height_std, lab.gradient_std, lab.tau) == (0.5, 0.1, 0.05, 90.0)
