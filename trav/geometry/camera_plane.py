"""The LiDAR stream's input: the scan rasterised on the camera image plane (after EPMF,
Tan et al. 2024), five channels ``(x, y, z, r, d)`` per pixel.

Each visible point (in front of the camera, inside the image, and, with ``occlusion=True``,
not hidden behind nearer points: :func:`trav.geometry.projection.project_points`) writes its
LiDAR-frame coordinates ``x, y, z`` (metres; x fwd, y left, z up), reflectance ``r`` and range
``d = ||(x, y, z)||`` (metres, from the LiDAR) into its nearest pixel. Where several points
share a pixel the one nearest to the camera wins; pixels without a point stay 0, so
``d > 0`` is the "has a point" mask the sparsity-aware encoder uses.
"""

from __future__ import annotations

import numpy as np

from trav.data import Calib
from trav.geometry.projection import Projection, project_points

#: channel order of :func:`lidar_camera_plane`'s output
CHANNELS = ("x", "y", "z", "r", "d")


def lidar_camera_plane(
    points: np.ndarray,
    calib: Calib,
    *,
    occlusion: bool = True,
    min_depth: float = 0.1,
    occlusion_radius: int = 2,
    occlusion_rel_tol: float = 0.1,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Rasterise a scan on the camera plane.

    Args:
        points: (N, 4) float (x, y, z, intensity) in the LiDAR frame ((N, 3) gives r = 0).
        calib: the camera's calibration; the output has its ``image_size`` (W, H).
        occlusion: drop points hidden behind nearer ones (the z-buffer test of
            :func:`~trav.geometry.projection.project_points`) before rasterising.
        min_depth, occlusion_radius, occlusion_rel_tol: passed to ``project_points``.
        out: optional (5, H, W) float32 buffer to fill (zeroed first) instead of a new array,
            for a streaming caller that keeps its buffers.

    Returns:
        (5, H, W) float32 ``(x, y, z, r, d)``; all zero where no point lands.
    """
    return camera_plane_projection(points, calib, occlusion=occlusion, min_depth=min_depth,
                                   occlusion_radius=occlusion_radius,
                                   occlusion_rel_tol=occlusion_rel_tol, out=out)[0]


def camera_plane_projection(
    points: np.ndarray,
    calib: Calib,
    *,
    occlusion: bool = True,
    min_depth: float = 0.1,
    occlusion_radius: int = 2,
    occlusion_rel_tol: float = 0.1,
    out: np.ndarray | None = None,
) -> tuple[np.ndarray, Projection]:
    """:func:`lidar_camera_plane` and the :class:`~trav.geometry.projection.Projection` it was
    made from (``valid``: the points seen in ``calib``'s image, after the occlusion test), so
    that a caller can look up per-point values at the same pixels without projecting twice."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise ValueError(f"points must be (N, 3) or (N, 4), got shape {pts.shape}")
    W, H = calib.image_size
    if out is None:
        out = np.zeros((5, H, W), dtype=np.float32)
    else:
        if out.shape != (5, H, W) or out.dtype != np.float32:
            raise ValueError(f"out must be (5, {H}, {W}) float32, got {out.shape} {out.dtype}")
        out.fill(0.0)
    proj = project_points(pts, calib, min_depth=min_depth, occlusion=occlusion,
                          occlusion_radius=occlusion_radius, occlusion_rel_tol=occlusion_rel_tol)
    idx = np.flatnonzero(proj.valid)
    if len(idx) == 0:
        return out, proj
    pix = proj.pixels[idx]
    flat = pix[:, 1] * W + pix[:, 0]
    # nearest point per pixel: sort by (pixel, camera depth) and keep each pixel's first
    order = np.lexsort((proj.depth[idx], flat))
    _, first = np.unique(flat[order], return_index=True)
    keep = idx[order[first]]
    flat = flat[order[first]]
    xyz = pts[keep, :3]
    r = pts[keep, 3] if pts.shape[1] > 3 else np.zeros(len(keep))
    vals = np.column_stack([xyz, r, np.linalg.norm(xyz, axis=1)]).astype(np.float32)
    out.reshape(5, -1)[:, flat] = vals.T
    return out, proj
