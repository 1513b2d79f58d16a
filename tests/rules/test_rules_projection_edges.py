"""``project_points`` at its edges: a point that rounds onto the image's first or last row or
column is valid and one that rounds just past it is not (pixel centres at integers, so the
image covers ``[-0.5, W - 0.5)`` by ``[-0.5, H - 0.5)``), and a scan of the wrong shape is a
``ValueError`` that names the shapes it takes."""

from __future__ import annotations

import numpy as np
import pytest

from trav.data import Calib

W, H = 8, 6


def _calib() -> Calib:
    """A pinhole camera with f = 10 px and its principal point at (0, 0), so a camera-frame
    point (x, y, 10) lands on pixel (x, y); the LiDAR frame is the camera frame."""
    K = np.array([[10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 1.0]])
    return Calib(K=K, T_cam_lidar=np.eye(4), image_size=(W, H))


@pytest.mark.parametrize("occlusion", [False, True])
def test_rows_and_columns_at_the_image_border(occlusion: bool):
    from trav.geometry.projection import project_points

    # each point alone in its pixel, so the z-buffer hides none of them
    inside = [(3.0, 0.0), (3.0, -0.4), (3.0, H - 1.0), (3.0, H - 1.4),
              (0.0, 2.0), (-0.4, 2.0), (W - 1.0, 2.0), (W - 1.4, 2.0)]
    outside = [(5.0, -0.6), (5.0, -1.0), (5.0, H - 0.4), (5.0, H + 0.0),
               (-0.6, 4.0), (-1.0, 4.0), (W - 0.4, 4.0), (W + 0.0, 4.0)]
    pts = np.array([[u, v, 10.0] for u, v in inside + outside])
    proj = project_points(pts, _calib(), occlusion=occlusion)
    np.testing.assert_allclose(proj.uv, pts[:, :2], atol=1e-9)  # each lands where it was put
    np.testing.assert_array_equal(proj.valid, [True] * len(inside) + [False] * len(outside))


@pytest.mark.parametrize("shape", [(5, 2), (6,), (2, 2, 3)])
def test_a_scan_of_the_wrong_shape_names_the_shapes_it_takes(shape: tuple[int, ...]):
    from trav.geometry.projection import project_points

    with pytest.raises(ValueError, match=r"points must be \(N, 3\) or \(N, 4\), got shape"):
        project_points(np.zeros(shape), _calib())


@pytest.mark.parametrize("lens", ["pinhole", "plumb_bob", "equidistant"])
def test_project_camera_points_takes_integer_points_and_an_empty_set(lens: str):
    from trav.geometry.projection import project_camera_points

    K = np.array([[100.0, 0.0, 50.0], [0.0, 100.0, 40.0], [0.0, 0.0, 1.0]])
    dist = {"pinhole": None, "plumb_bob": np.array([-0.1, 0.01, 0.0, 0.0, 0.0]),
            "equidistant": np.array([0.01, 0.0, 0.0, 0.0])}[lens]
    model = "equidistant" if lens == "equidistant" else "plumb_bob"
    calib = Calib(K=K, T_cam_lidar=np.eye(4), image_size=(100, 80), dist=dist, distortion_model=model)
    pts = np.array([[1, 2, 5], [0, 0, 3], [-2, 1, 4]])
    got = project_camera_points(pts, calib)
    assert got.dtype == np.float64 and got.shape == (3, 2)
    np.testing.assert_allclose(got, project_camera_points(pts.astype(np.float64), calib), atol=1e-12)
    np.testing.assert_allclose(got[1], [50.0, 40.0], atol=1e-9)  # on the axis: the principal point
    assert project_camera_points(np.zeros((0, 3)), calib).shape == (0, 2)


def test_pinhole_projection_of_points_at_depth_zero_raises_no_warning():
    """Only points in front are meaningful, but a caller may hand in the whole set: x / 0 and
    0 / 0 come back non-finite, quietly."""
    import warnings

    from trav.geometry.projection import project_camera_points

    pts = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = project_camera_points(pts, _calib())
    assert not np.isfinite(got[:2]).all(axis=1).any()
    np.testing.assert_array_equal(got[2], [0.0, 0.0])


def test_pinhole_projection_reads_the_skew_of_k():
    from trav.geometry.projection import project_camera_points

    K = np.array([[100.0, 5.0, 50.0], [0.0, 80.0, 40.0], [0.0, 0.0, 1.0]])
    calib = Calib(K=K, T_cam_lidar=np.eye(4), image_size=(100, 80))
    got = project_camera_points(np.array([[1.0, 2.0, 5.0]]), calib)
    # x/z = 0.2, y/z = 0.4: u = 100 * 0.2 + 5 * 0.4 + 50 = 72, v = 80 * 0.4 + 40 = 72
    np.testing.assert_allclose(got, [[72.0, 72.0]], atol=1e-12)
