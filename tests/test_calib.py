"""Calib: the optional LiDAR->base transform is validated as a rigid motion and survives a
resize."""

import numpy as np
import pytest

from trav.data import Calib, check_rigid


def _K():
    return np.array([[100.0, 0, 32], [0, 100.0, 24], [0, 0, 1]])


def test_base_frame_kept_through_scaled():
    Tb = np.eye(4)
    Tb[:3, :3] = np.array([[np.cos(0.3), 0, np.sin(0.3)], [0, 1, 0], [-np.sin(0.3), 0, np.cos(0.3)]])
    Tb[2, 3] = 1.2
    c = Calib(_K(), np.eye(4), (64, 48), T_base_lidar=Tb)
    half = c.scaled(0.5)
    np.testing.assert_allclose(half.T_base_lidar, Tb)
    assert half.image_size == (32, 24)
    assert Calib(_K(), np.eye(4), (64, 48)).T_base_lidar is None


@pytest.mark.parametrize("bad", [np.diag([2.0, 2.0, 2.0, 1.0]), np.diag([1.0, 1.0, -1.0, 1.0])])
def test_scaled_or_reflected_base_frame_is_refused(bad):
    with pytest.raises(ValueError, match="not a rotation"):
        Calib(_K(), np.eye(4), (64, 48), T_base_lidar=bad)


def test_check_rigid_accepts_a_rotation_and_names_the_transform():
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    check_rigid(T, "x")
    T[3] = [0, 0, 1, 1]
    with pytest.raises(ValueError, match="my_T last row"):
        check_rigid(T, "my_T")
