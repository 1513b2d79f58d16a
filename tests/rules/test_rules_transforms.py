"""``invert_se3`` on a batch and on float32 input: each (4, 4) of a (..., 4, 4) stack is
inverted on its own (the rotations transposed per matrix, not across the batch), and the
result is float64 (a float32 pose file must not make every later transform float32)."""

from __future__ import annotations

import numpy as np

from trav.geometry.transforms import invert_se3


def _pose(yaw: float, pitch: float, t: tuple[float, float, float]) -> np.ndarray:
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry
    T[:3, 3] = t
    return T


def test_a_batch_is_inverted_matrix_by_matrix():
    Ts = np.stack([_pose(0.3, 0.1, (1, 2, 3)), _pose(-1.2, 0.4, (-4, 0.5, 2)), _pose(2.0, -0.2, (0, 0, -1))])
    inv = invert_se3(Ts)
    assert inv.shape == (3, 4, 4)
    for T, Ti in zip(Ts, inv, strict=True):
        np.testing.assert_allclose(Ti, np.linalg.inv(T), atol=1e-12)
        np.testing.assert_allclose(Ti, invert_se3(T), atol=0)
    grid = np.stack([Ts, Ts[::-1]])  # (2, 3, 4, 4)
    np.testing.assert_allclose(invert_se3(grid)[1], inv[::-1], atol=0)


def test_float32_poses_invert_to_float64():
    T = _pose(0.7, 0.2, (10.5, -3.25, 1.0)).astype(np.float32)
    inv = invert_se3(T)
    assert inv.dtype == np.float64
    np.testing.assert_allclose(inv @ T.astype(np.float64), np.eye(4), atol=1e-6)


def test_transform_points_names_the_shapes_it_takes():
    import pytest

    from trav.geometry.transforms import transform_points

    for bad in (np.zeros((4, 2)), np.zeros(6), np.zeros((2, 3, 3))):
        with pytest.raises(ValueError, match=r"^points must be \(N, 3\+\), got shape"):
            transform_points(np.eye(4), bad)
    np.testing.assert_array_equal(transform_points(np.eye(4), np.ones((2, 4))), np.ones((2, 3)))
