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
