"""Geometry helpers at their edges: ``pixel_lookup`` for coordinates off the image (clipped
to the border, as documented), ``disk_dilate`` at radius 0 and 1, ``geometric_baseline`` with
a 0/1 mask and its default tau, and ``geometric_score``'s defaults (RELLIS-3D's conf values)."""

from __future__ import annotations

import numpy as np
import pytest


def test_pixel_lookup_clips_coordinates_off_the_image_to_its_border():
    from trav.geometry.projection import pixel_lookup

    H, W = 4, 5
    img = np.arange(H * W).reshape(H, W)  # value = 5 row + col
    uv = np.array([[-3.0, 1.0], [0.0, 1.0], [6.0, 2.0], [4.4, 2.0], [2.0, -2.0], [2.0, 7.0], [1.6, 2.5]])
    want = [5 * 1 + 0, 5 * 1 + 0, 5 * 2 + 4, 5 * 2 + 4, 5 * 0 + 2, 5 * 3 + 2, 5 * 2 + 2]  # (1.6, 2.5): v rounds to even 2
    np.testing.assert_array_equal(pixel_lookup(img, uv), want)
    rgb = np.stack([img, -img], -1)
    np.testing.assert_array_equal(pixel_lookup(rgb, uv)[:, 1], -np.array(want))


def test_disk_dilate_radius_1_is_the_3x3_cross_and_0_returns_a_bool_copy():
    import cv2

    from trav.labelers.common import disk_dilate

    m = np.zeros((5, 5), np.uint8)
    m[2, 2] = 1
    out = disk_dilate(m, 1.0)
    want = np.zeros((5, 5), bool)
    want[1:4, 1:4] = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3)).astype(bool)
    np.testing.assert_array_equal(out, want)
    assert want.sum() == 5  # OpenCV's 3 x 3 ellipse is the cross
    z = disk_dilate(m, 0.0)
    assert z.dtype == bool and z.sum() == 1 and z[2, 2]


def test_geometric_baseline_reads_a_0_1_mask_as_bool_and_defaults_to_the_80th_percentile():
    from trav.geometry.terrain import geometric_baseline

    values = np.array([5.0, 1.0, 2.0, 3.0, 4.0, np.nan, 100.0], np.float32)
    mask = np.array([0, 1, 1, 1, 1, 1, 0], np.uint8)  # 1..4 and a NaN inside
    want = float(np.percentile([1.0, 2.0, 3.0, 4.0], 80))
    assert want == pytest.approx(3.4)
    assert geometric_baseline(values, mask) == pytest.approx(want, abs=1e-12)
    assert geometric_baseline(values, mask.astype(bool), tau=80.0) == pytest.approx(want, abs=1e-12)
    assert isinstance(geometric_baseline(values, mask), float)


def test_geometric_score_defaults_are_rellis_conf_values():
    """tau 80, c_step 0.1, c_slope 0.15, w 0.5 / 0.5, 0.2 m cells, 1-cell neighbourhood,
    80 m range, 3 neighbours: conf/labeler/ours.yaml with conf/dataset/rellis.yaml. On a rough
    scan reaching past 80 m every one of them changes the result."""
    from trav.geometry.terrain import geometric_score

    rng = np.random.default_rng(0)
    n = 4000
    pts = np.column_stack([rng.uniform(-6, 6, n), rng.uniform(-6, 6, n), rng.normal(-1, 0.04, n)])
    pts[:300, 2] += rng.uniform(0.1, 0.5, 300)
    far = np.column_stack([rng.uniform(80.1, 80.9, 60), rng.uniform(-0.3, 0.3, 60), rng.normal(-1, 0.04, 60)])
    pts = np.vstack([pts, far])
    fp = (np.abs(pts[:, 1]) < 1.0) & (pts[:, 0] > 0) & (pts[:, 0] < 6)
    explicit = {"tau": 80.0, "c_step": 0.1, "c_slope": 0.15, "w_step": 0.5, "w_slope": 0.5, "cell": 0.2,
                "neighbourhood": 1, "max_range": 80.0, "min_neighbours": 3}
    base = geometric_score(pts, fp)
    ref = geometric_score(pts, fp, **explicit)
    for k in ("step", "slope", "t_geo"):
        np.testing.assert_array_equal(base[k], ref[k])
    for key, other in (("tau", 81.0), ("c_step", 1.1), ("c_slope", 1.15), ("neighbourhood", 2),
                       ("max_range", 81.0), ("min_neighbours", 6), ("cell", 0.3)):
        alt = geometric_score(pts, fp, **{**explicit, key: other})
        assert not np.array_equal(np.nan_to_num(alt["t_geo"], nan=-1), np.nan_to_num(ref["t_geo"], nan=-1)), key


def test_t_geo_computes_in_float64_from_float32_input():
    """float32 step and slope (a LiDAR's usual dtype) -> float64 T_geo equal to the float64
    computation to 1e-12, not float32 rounding."""
    from trav.geometry.terrain import t_geo

    step = np.array([0.013, 0.2, 0.37], np.float32)
    slope = np.array([0.31, 0.05, 0.6], np.float32)
    kw = {"b_step": 0.01, "b_slope": 0.1, "c_step": 0.1, "c_slope": 0.15, "w_step": 0.5, "w_slope": 0.5}
    got = t_geo(step, slope, **kw)
    s64, a64 = step.astype(np.float64), slope.astype(np.float64)
    want = 0.5 * np.exp(-np.maximum(0, s64 - 0.01) / 0.1) + 0.5 * np.exp(-np.maximum(0, a64 - 0.1) / 0.15)
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_t_geo_needs_the_slope_when_it_is_weighted():
    from trav.geometry.terrain import t_geo

    kw = {"b_step": 0.0, "b_slope": 0.0, "c_step": 0.1, "c_slope": 0.15, "w_step": 0.5}
    with pytest.raises(ValueError, match=r"^t_geo: slope is required when w_slope != 0$"):
        t_geo(np.array([0.1]), None, w_slope=0.5, **kw)
    np.testing.assert_allclose(t_geo(np.array([0.1]), None, w_slope=0.0, **kw), [0.5 * np.exp(-1.0)])


def test_the_sparse_zbuffer_hides_by_its_window_and_keeps_the_tolerance_limit():
    """A near point (depth 8) at pixel (3, 2) of a 7 x 5 image, radius 1 (a 3 x 3 min filter),
    rel_tol 0.25 (limit 8 * 1.25 + 1e-9): far points (depth 20) in the 8 pixels around it are
    hidden, 2 px away in any direction they are not; at its own pixel a point at exactly the
    limit stays, one 1e-7 beyond it goes. With radius 0 only its own pixel is shadowed."""
    from trav.geometry.projection import _visible_zbuffer

    limit = 8.0 * 1.25 + 1e-9
    pts = [((3, 2), 8.0, True), ((3, 2), limit, True), ((3, 2), 10.0 + 1e-7, False)]
    pts += [((3 + dc, 2 + dr), 20.0, False) for dc in (-1, 0, 1) for dr in (-1, 0, 1) if (dc, dr) != (0, 0)]
    pts += [((1, 2), 20.0, True), ((5, 2), 20.0, True), ((3, 0), 20.0, True), ((3, 4), 20.0, True),
            ((0, 0), 20.0, True)]
    pix = np.array([p for p, _, _ in pts], np.int64)
    depth = np.array([d for _, d, _ in pts], np.float64)
    want = np.array([v for _, _, v in pts])
    np.testing.assert_array_equal(_visible_zbuffer(pix, depth, 7, 5, 1, 0.25), want)
    own = (pix == [3, 2]).all(1)
    np.testing.assert_array_equal(_visible_zbuffer(pix, depth, 7, 5, 0, 0.25), ~own | want)
