"""RALCF's interpolation with points beyond the image or never reaching 1, and the base
frame's transform reaching its LiDAR scores (the toy scene's calibration has none)."""

from __future__ import annotations

import dataclasses

import numpy as np

from trav.labelers.ralcf import interpolate_scores


def test_points_beyond_the_bottom_and_right_edges_interpolate_inside_the_image():
    """A triangle reaching past the bottom-right corner of an 8 x 8 image, score 1 along its
    top edge (v = 0) falling to 0 at v = 20: inside the image the plane 1 - v / 20."""
    uv = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 20.0]], np.float32)
    out = interpolate_scores(uv, np.array([1.0, 1.0, 0.0]), (8, 8))
    v, u = np.mgrid[0:8, 0:8]
    np.testing.assert_allclose(out, 1.0 - v / 20.0, atol=1e-6)


def test_points_all_left_of_or_above_the_image_give_all_nan():
    out = interpolate_scores(np.array([[-9.0, 1.0], [-5.0, 1.0], [-9.0, 6.0]], np.float32),
                             np.array([1.0, 1.0, 1.0]), (8, 8))
    assert np.isnan(out).all()
    out = interpolate_scores(np.array([[1.0, -9.0], [6.0, -9.0], [1.0, -5.0]], np.float32),
                             np.array([1.0, 1.0, 1.0]), (8, 8))
    assert np.isnan(out).all()


def test_an_interpolation_that_never_reaches_1_is_all_nan():
    """RALCF keeps only the rows from the topmost certain road pixel down; without one (every
    score under 1) nothing is kept."""
    uv = np.array([[0.0, 0.0], [7.0, 0.0], [0.0, 7.0], [7.0, 7.0]], np.float32)
    out = interpolate_scores(uv, np.array([0.9, 0.9, 0.2, 0.2]), (8, 8))
    assert out.dtype == np.float32 and np.isnan(out).all()


def test_the_calibrations_base_frame_reaches_the_lidar_scores(monkeypatch):
    """With ``T_base_lidar`` (LiDAR 1 m above the base origin) the point scores get that very
    transform."""
    from tests import labeler_scene as scene
    from trav.labelers import ralcf as mod

    seen = {}
    real = mod.ralcf_point_scores

    def spy(*args, **kw):
        seen.update(kw)
        return real(*args, **kw)

    monkeypatch.setattr(mod, "ralcf_point_scores", spy)
    seq, _ = scene.sequence(traj=scene.trajectory(rate=10.0))
    frame = seq[0]
    T = np.eye(4)
    T[2, 3] = 1.0
    frame.calib = dataclasses.replace(frame.calib, T_base_lidar=T)
    mod.RalcfLabeler(features=scene.ColourFeatures(), footprint=scene.footprint(), crf_backend="torch",
                     crf_iters=1).label(seq, frame)
    assert seen["T_base_lidar"] is frame.calib.T_base_lidar
