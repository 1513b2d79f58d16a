"""Projecting LiDAR points into the camera image, with occlusion-aware visibility.

Frames: input points are in the LiDAR frame (x fwd, y left, z up); ``calib.T_cam_lidar``
takes them to the OpenCV camera frame (x right, y down, z fwd); pixels are ``(u, v)`` =
(column, row) with the origin at the centre of the top-left pixel, so pixel ``(c, r)`` covers
``[c-0.5, c+0.5) x [r-0.5, r+0.5)`` and :func:`pixel_lookup` rounds to the nearest pixel.

Camera models (``calib.distortion_model``): OpenCV's pinhole model with ``calib.dist``
(``cv2.projectPoints``: plumb-bob, rational, thin-prism) and the equidistant fisheye
(``cv2.fisheye.projectPoints``). **Field-of-view guard**: a distortion polynomial is only a
model of the lens inside the field it was calibrated on; beyond the angle where its radial
mapping stops increasing, it folds points from outside the view back into the image (f=300,
k1=-0.4 maps a point 56 degrees off-axis into a 640 px wide image). :func:`fov_radius` finds
that angle; points beyond it are invalid (:func:`in_field_of_view`), here and for footprints.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from trav.data import Calib
from trav.geometry.transforms import transform_points


@dataclass
class Projection:
    """Result of :func:`project_points` for N input points.

    Attributes:
        uv: (N, 2) float64 pixel coordinates ``(u col, v row)``; meaningless (but finite or NaN)
            where not ``valid``.
        depth: (N,) float64 camera-frame z (metres); may be <= 0 for points behind the camera.
        valid: (N,) bool: in front of the camera (``depth > min_depth``), inside the lens
            model's field of view (:func:`in_field_of_view`), the rounded pixel lies inside the
            image ``[0, W) x [0, H)``, and, with ``occlusion=True``, not occluded.
    """

    uv: np.ndarray
    depth: np.ndarray
    valid: np.ndarray

    @property
    def pixels(self) -> np.ndarray:
        """(N, 2) int64 nearest pixel ``(col, row)`` of each point (garbage where not valid)."""
        uv = np.nan_to_num(self.uv, nan=-1.0, posinf=-1.0, neginf=-1.0)
        return np.rint(uv).astype(np.int64)


#: off-axis angles (radians) sampled to find where a lens model stops being monotonic
_THETA = np.linspace(0.0, np.deg2rad(89.9), 4000)


@functools.lru_cache(maxsize=64)
def _fov_radius(model: str, dist: tuple[float, ...]) -> float:
    theta = _THETA
    if model == "equidistant":
        k = np.zeros(4)
        k[: min(4, len(dist))] = dist[:4]
        t2 = theta * theta
        rd = theta * (1 + k[0] * t2 + k[1] * t2**2 + k[2] * t2**3 + k[3] * t2**4)
        den = np.ones_like(theta)
    else:  # OpenCV pinhole: radial part k1 k2 (p1 p2) k3 | k4 k5 k6 (rational)
        k = np.zeros(8)
        k[: min(8, len(dist))] = dist[:8]
        r = np.tan(theta)
        r2 = r * r
        num = 1 + k[0] * r2 + k[1] * r2**2 + k[4] * r2**3
        den = 1 + k[5] * r2 + k[6] * r2**2 + k[7] * r2**3
        with np.errstate(divide="ignore", invalid="ignore"):
            rd = r * num / den
    bad = ~(np.isfinite(rd) & (den > 0))
    bad[1:] |= np.diff(rd) <= 0
    if not bad.any():
        return float("inf")
    first = int(np.argmax(bad))
    return float(np.tan(theta[max(first - 1, 0)]))


def fov_radius(calib: Calib) -> float:
    """Largest normalised radius ``sqrt(x^2 + y^2) / z`` (= tan of the off-axis angle) up to
    which ``calib``'s lens model is monotonic, i.e. maps distinct angles to distinct image
    radii; ``inf`` for an undistorted pinhole or a model monotonic up to 89.9 degrees.

    Only the radial terms decide it (tangential and thin-prism terms are small corrections).
    Pinhole: ``r_d = r (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)``;
    equidistant: ``theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8)``."""
    if calib.dist is None and not calib.is_fisheye:
        return float("inf")
    d = () if calib.dist is None else tuple(float(v) for v in calib.dist)
    return _fov_radius(calib.distortion_model, d)


def in_field_of_view(pts_cam: np.ndarray, calib: Calib, min_depth: float = 0.0) -> np.ndarray:
    """(N, 3) camera-frame points -> (N,) bool: finite, ``z > min_depth`` and inside the lens
    model's field of view (:func:`fov_radius`). Pixel bounds are not checked here."""
    p = np.asarray(pts_cam, dtype=np.float64).reshape(-1, 3)
    ok = np.isfinite(p).all(axis=1) & (p[:, 2] > min_depth)
    rmax = fov_radius(calib)
    if np.isfinite(rmax):
        with np.errstate(divide="ignore", invalid="ignore"):
            r2 = (p[:, 0] ** 2 + p[:, 1] ** 2) / (p[:, 2] ** 2)
        ok &= r2 < rmax * rmax
    return ok


def project_camera_points(pts_cam: np.ndarray, calib: Calib) -> np.ndarray:
    """(N, 3) camera-frame points -> (N, 2) float64 pixels with ``calib.K`` and the lens model
    (``cv2.projectPoints`` with ``calib.dist``, or ``cv2.fisheye.projectPoints`` for the
    equidistant model). Only meaningful for points with z > 0 inside the field of view
    (:func:`in_field_of_view`)."""
    pts_cam = np.asarray(pts_cam, dtype=np.float64).reshape(-1, 3)
    if len(pts_cam) == 0:
        return np.zeros((0, 2))
    if calib.is_fisheye:
        uv, _ = cv2.fisheye.projectPoints(pts_cam.reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                          calib.K, calib.dist)
        return uv.reshape(-1, 2).astype(np.float64)
    if calib.dist is not None:
        uv, _ = cv2.projectPoints(pts_cam, np.zeros(3), np.zeros(3), calib.K, calib.dist)
        return uv.reshape(-1, 2).astype(np.float64)
    z = pts_cam[:, 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = pts_cam[:, :2] / z
    K = calib.K
    u = K[0, 0] * xy[:, 0] + K[0, 1] * xy[:, 1] + K[0, 2]
    v = K[1, 1] * xy[:, 1] + K[1, 2]
    return np.stack([u, v], axis=1)


def _visible_zbuffer(
    pix: np.ndarray, depth: np.ndarray, W: int, H: int, radius: int, rel_tol: float
) -> np.ndarray:
    """Visibility of in-image points from a sparse z-buffer.

    A plain per-pixel z-buffer is not enough for LiDAR: the scan is sparse in the image, so a
    far point behind a wall usually lands on a pixel that no wall point hit and would be kept
    ("leaking" through the gaps between near points). We therefore take the per-pixel minimum
    depth, spread it with a ``(2*radius+1)^2`` min filter (which closes gaps up to about
    ``2*radius`` px), and keep a point iff ``depth <= local_min * (1 + rel_tol)``; the
    relative tolerance keeps points on the same (possibly oblique) surface visible.

    Args:
        pix: (M, 2) int64 ``(col, row)`` inside the image. depth: (M,) float64 > 0.
    Returns:
        (M,) bool visible.
    """
    buf = np.full((H, W), np.inf, dtype=np.float32)
    np.minimum.at(buf, (pix[:, 1], pix[:, 0]), depth.astype(np.float32))
    if radius > 0:
        kernel = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)
        # cv2.erode is a min filter; inf is a valid float32 and stays the identity
        buf = cv2.erode(buf, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=np.inf)
    local_min = buf[pix[:, 1], pix[:, 0]].astype(np.float64)
    return depth <= local_min * (1.0 + rel_tol) + 1e-9


def project_points(
    points_lidar: np.ndarray,
    calib: Calib,
    *,
    min_depth: float = 0.1,
    occlusion: bool = False,
    occlusion_radius: int = 2,
    occlusion_rel_tol: float = 0.1,
) -> Projection:
    """Project LiDAR-frame points into the image of ``calib``.

    Args:
        points_lidar: (N, 3) or (N, 4) (x, y, z[, intensity]) in the LiDAR frame.
        calib: camera intrinsics ``K`` (+ ``dist``), ``T_cam_lidar`` and ``image_size``.
        min_depth: points with camera z <= this (metres) are invalid (behind / too close).
        occlusion: also drop points hidden behind nearer ones (see :func:`_visible_zbuffer`).
        occlusion_radius: min-filter radius in pixels for the occlusion test.
        occlusion_rel_tol: relative depth tolerance of the occlusion test.

    Returns:
        :class:`Projection` with ``uv`` (N, 2), ``depth`` (N,), ``valid`` (N,).
    """
    pts = np.asarray(points_lidar)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise ValueError(f"points must be (N, 3) or (N, 4), got shape {pts.shape}")
    N = len(pts)
    W, H = calib.image_size
    pc = transform_points(calib.T_cam_lidar, pts)
    depth = pc[:, 2].copy()
    front = in_field_of_view(pc, calib, min_depth)
    uv = np.full((N, 2), np.nan)
    uv[front] = project_camera_points(pc[front], calib)
    pix = np.rint(np.nan_to_num(uv, nan=-1.0, posinf=-1.0, neginf=-1.0))
    valid = (
        front
        & np.isfinite(uv).all(axis=1)
        & (pix[:, 0] >= 0) & (pix[:, 0] < W)
        & (pix[:, 1] >= 0) & (pix[:, 1] < H)
    )
    if occlusion and valid.any():
        idx = np.flatnonzero(valid)
        vis = _visible_zbuffer(
            pix[idx].astype(np.int64), depth[idx], W, H, int(occlusion_radius), occlusion_rel_tol
        )
        valid[idx[~vis]] = False
    return Projection(uv=uv, depth=depth, valid=valid)


def pixel_lookup(image_or_mask: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Nearest-pixel gather: ``image[round(v), round(u)]`` for each ``(u, v)``.

    Args:
        image_or_mask: (H, W) or (H, W, C) array of any dtype.
        uv: (N, 2) pixel coordinates ``(u col, v row)``; must be valid (inside the image after
            rounding), e.g. ``proj.uv[proj.valid]``. Out-of-image coordinates are clipped to
            the border rather than raising.

    Returns:
        (N,) or (N, C) array of ``image_or_mask``'s dtype.
    """
    img = np.asarray(image_or_mask)
    H, W = img.shape[:2]
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    c = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, W - 1)
    r = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, H - 1)
    return img[r, c]
