"""Rigid transforms on point arrays.

Convention (see :mod:`trav.data`): ``T_a_b`` is a (4, 4) float64 homogeneous matrix mapping
points from frame ``b`` into frame ``a``: ``p_a = T_a_b @ p_b``.
"""

from __future__ import annotations

import numpy as np


def transform_points(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply the rigid/affine transform ``T`` to points.

    Args:
        T: (4, 4) homogeneous transform ``T_a_b``.
        pts: (N, 3) points in frame ``b`` (extra columns, e.g. intensity, are ignored when
            ``pts`` is (N, >=3)).

    Returns:
        (N, 3) float64 points in frame ``a``.
    """
    T = np.asarray(T, dtype=np.float64)
    p = np.asarray(pts, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < 3:
        raise ValueError(f"points must be (N, 3+), got shape {p.shape}")
    p = p[:, :3]
    return p @ T[:3, :3].T + T[:3, 3]


def invert_se3(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform ``T`` (rotation + translation), computed in closed form
    (``R^T, -R^T t``) so it stays exactly rigid. Accepts (4, 4) or a batch (..., 4, 4)."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def geometry_points(points: np.ndarray, calib) -> np.ndarray:
    """(N, 3+) LiDAR-frame points -> (N, 3) float64 in the frame geometry runs in: the
    gravity-aligned base frame when ``calib.T_base_lidar`` is given (x forward, y left, z up,
    origin on the ground), else the LiDAR frame itself (a copy of x, y, z)."""
    if calib.T_base_lidar is None:
        return np.asarray(points, dtype=np.float64)[:, :3].copy()
    return transform_points(calib.T_base_lidar, points)
