"""``in_field_of_view`` with a lens whose model folds back (f = 300 px, k1 = -0.4: the radial
map ``r (1 - 0.4 r^2)`` stops increasing at ``r = 1 / sqrt(1.2) = 0.913``): a point is in view
iff it is finite, in front (``z > min_depth``) and its normalised radius
``sqrt(x^2 + y^2) / z`` is strictly below that fold, whichever side of the axis it is on and
whatever its depth; points at ``z = 0`` are answered without a warning."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from trav.data import Calib


def _calib() -> Calib:
    K = np.array([[300.0, 0.0, 320.0], [0.0, 300.0, 240.0], [0.0, 0.0, 1.0]])
    return Calib(K=K, T_cam_lidar=np.eye(4), image_size=(640, 480),
                 dist=np.array([-0.4, 0.0, 0.0, 0.0, 0.0]))


def test_the_fold_of_k1_minus_0_4_is_at_1_over_sqrt_1_2():
    from trav.geometry.projection import fov_radius

    R = fov_radius(_calib())
    # sampled at 4000 angles up to 89.9 degrees: the last increasing sample, within one step
    # (0.022 deg, 7e-4 in tan at 42 deg) of the fold
    assert R == pytest.approx(1 / np.sqrt(1.2), abs=1e-3)


@pytest.mark.parametrize("z", [3.0, 0.5])
def test_in_view_iff_the_normalised_radius_is_below_the_fold(z: float):
    from trav.geometry.projection import fov_radius, in_field_of_view

    R = fov_radius(_calib())
    rows, want = [], []
    for frac, ok in [(0.99, True), (1.01, False), (1.06, False)]:  # 1.06 R = 0.96 < 1
        r = frac * R * z
        for x, y in [(r, 0.0), (-r, 0.0), (0.0, r), (0.0, -r), (r / np.sqrt(2), -r / np.sqrt(2))]:
            rows.append((x, y, z))
            want.append(ok)
    got = in_field_of_view(np.array(rows), _calib())
    np.testing.assert_array_equal(got, want)


def test_a_point_exactly_on_the_fold_is_out_of_view():
    from trav.geometry.projection import fov_radius, in_field_of_view

    R = fov_radius(_calib())
    pts = np.array([[R, 0.0, 1.0], [0.0, -R, 1.0], [np.nextafter(R, 0.0), 0.0, 1.0]])
    np.testing.assert_array_equal(in_field_of_view(pts, _calib()), [False, False, True])


def test_behind_or_too_near_stays_out_even_on_the_axis():
    from trav.geometry.projection import in_field_of_view

    pts = np.array([[0.1, 0.0, -3.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.05], [np.nan, 0.0, 2.0], [0.0, 0.0, 2.0]])
    np.testing.assert_array_equal(in_field_of_view(pts, _calib(), 0.1), [False, False, False, False, True])


def test_points_at_depth_zero_raise_no_warning():
    from trav.geometry.projection import in_field_of_view

    pts = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 2.0]])  # x / 0 and 0 / 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = in_field_of_view(pts, _calib())
    np.testing.assert_array_equal(got, [False, False, True])


def test_an_equidistant_lens_folds_where_theta_times_its_polynomial_does():
    """theta_d = theta (1 - 0.3 theta^2) stops increasing at theta = 1 / sqrt(0.9) (60.4 deg):
    the fold is tan of that, 1.74, not the pinhole model's r = 1 / sqrt(0.9) = 1.054 for the
    same coefficient; the ideal equidistant lens (no coefficients) does not fold."""
    from trav.geometry.projection import fov_radius

    K = np.array([[300.0, 0.0, 320.0], [0.0, 300.0, 240.0], [0.0, 0.0, 1.0]])

    def fisheye(dist):
        return Calib(K=K, T_cam_lidar=np.eye(4), image_size=(640, 480), dist=dist,
                     distortion_model="equidistant")

    R = fov_radius(fisheye(np.array([-0.3, 0.0, 0.0, 0.0])))
    assert R == pytest.approx(np.tan(1 / np.sqrt(0.9)), rel=2e-3)
    assert fov_radius(fisheye(None)) == np.inf
    assert fov_radius(fisheye(np.zeros(4))) == np.inf
