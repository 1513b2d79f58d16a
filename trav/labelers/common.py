"""Pieces the three labelers share: the future trajectory of a frame, its footprint in the
image and in the BEV, the projected scan, and footprint point prompts.

Frames follow :mod:`trav.data` (LiDAR x fwd / y left / z up, OpenCV camera, pixels ``(u, v)``).
Every check that makes a frame unlabelable raises :class:`~trav.labelers.base.SkipFrame` with
one of the reasons the label store counts: ``"no pose"``, ``"no future motion"``,
``"footprint not in view"``, ``"no points in view"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trav.data import Frame, Sequence
from trav.geometry import (
    BevGrid,
    Projection,
    farthest_point_sampling,
    footprint_bev_mask,
    footprint_image_mask,
    geometry_points,
    points_in_mask_bev,
    project_points,
)
from trav.labelers.base import SkipFrame


@dataclass
class FutureTrajectory:
    """The poses a frame's footprint is built from.

    Attributes:
        poses: (k, 4, 4) float64 ``T_world_lidar``; row 0 is the frame's own pose.
        times: (k,) float64 seconds of those poses (row 0: the frame's timestamp).
    """

    poses: np.ndarray
    times: np.ndarray

    @property
    def travel(self) -> float:
        """Largest horizontal distance (m) of a future pose from the current one."""
        if len(self.poses) < 2:
            return 0.0
        d = self.poses[1:, :2, 3] - self.poses[0, :2, 3]
        return float(np.hypot(d[:, 0], d[:, 1]).max())


def future_trajectory(
    seq: Sequence, frame: Frame, footprint, *, n: int | None = None, horizon_s: float | None = None,
    min_travel: float = 0.5,
) -> FutureTrajectory:
    """The poses a frame's footprint is built from (:meth:`Sequence.future`, the selection
    inspect draws): the frame's pose and the next ``footprint.n_future`` trajectory poses, cut
    to ``footprint.horizon_s`` seconds when set. ``n`` / ``horizon_s`` override the robot's
    values for a labeler with its own look-ahead (EVAA's 3 s, the footprint labeler's).

    Raises SkipFrame("no pose") without a pose, SkipFrame("no future motion") when no kept
    pose lies ``min_travel`` metres (horizontally) or more from the current one.
    """
    i = frame.index
    if frame.pose is None or not seq.has_poses or not bool(seq.pose_valid[i]):
        raise SkipFrame("no pose")
    n = footprint.n_future if n is None else n
    horizon = footprint.horizon_s if horizon_s is None else horizon_s
    poses, times = seq.future(i, int(n), horizon)
    if len(poses) == 0:
        raise SkipFrame("no pose")
    out = FutureTrajectory(poses=poses, times=times)
    if out.travel < min_travel:
        raise SkipFrame("no future motion")
    return out


def footprint_in_image(frame: Frame, traj: FutureTrajectory, *, h: float, r: float,
                       min_pixels: int = 20) -> np.ndarray:
    """(H, W) bool: the union of the future footprints in the frame's image, minus the robot's
    own body (``frame.ego_mask``: no prompt may land on it); raises SkipFrame("footprint not
    in view") when fewer than ``min_pixels`` pixels are set."""
    mask = footprint_image_mask(frame.pose, traj.poses, frame.calib, h=h, r=r)
    if frame.ego_mask is not None:
        mask &= ~frame.ego_mask
    if int(mask.sum()) < min_pixels:
        raise SkipFrame("footprint not in view")
    return mask


def points_in_footprint_bev(frame: Frame, traj: FutureTrajectory, *, h: float, r: float,
                            grid: BevGrid | None = None) -> np.ndarray:
    """(N,) bool: which scan points lie (in xy of the current geometry frame: the base frame
    with ``calib.T_base_lidar``, else the LiDAR frame) inside the BEV footprint.

    The grid is sized to the footprint's own extent (plus a margin) so a long horizon never
    falls off a fixed map; ``grid`` overrides it."""
    T_bl = frame.calib.T_base_lidar
    if grid is None:
        from trav.geometry.transforms import invert_se3, transform_points

        c = transform_points(frame.calib.T_geo_lidar @ invert_se3(frame.pose), traj.poses[:, :3, 3])[:, :2]
        m = r + 1.0
        grid = BevGrid((float(c[:, 0].min() - m), float(c[:, 0].max() + m)),
                       (float(c[:, 1].min() - m), float(c[:, 1].max() + m)), resolution=0.1)
    bev = footprint_bev_mask(frame.pose, traj.poses, grid, h=h, r=r, T_base_lidar=T_bl)
    return points_in_mask_bev(geometry_points(frame.points, frame.calib), grid, bev)


def project_scan(frame: Frame, *, occlusion: bool = True, occlusion_radius: int = 2) -> Projection:
    """Project ``frame.points`` into its image (z-buffered); points landing on the robot's own
    body (``frame.ego_mask``: the body hides what they hit) are not valid. Raises
    SkipFrame("no points in view") when no point lands in the image."""
    proj = project_points(frame.points, frame.calib, occlusion=occlusion,
                          occlusion_radius=occlusion_radius)
    if frame.ego_mask is not None and proj.valid.any():
        idx = np.flatnonzero(proj.valid)
        px = proj.pixels[idx]
        proj.valid[idx[frame.ego_mask[px[:, 1], px[:, 0]]]] = False
    if not proj.valid.any():
        raise SkipFrame("no points in view")
    return proj


def mask_pixels(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool -> (M, 2) float32 ``(u, v)`` of its set pixels."""
    v, u = np.nonzero(mask)
    return np.stack([u, v], axis=1).astype(np.float32)


def fps_prompts(uv: np.ndarray, k: int, max_candidates: int = 20000) -> np.ndarray:
    """``k`` prompts spread over the (M, 2) pixels ``uv`` by farthest point sampling.

    For very large sets a fixed stride subsample (``max_candidates`` points) goes into FPS
    first; FPS only needs the set's extent, so this keeps it O(k * max_candidates).
    Returns (min(k, M), 2) float32; deterministic (FPS starts at the point nearest the centroid).
    """
    uv = np.asarray(uv, dtype=np.float32).reshape(-1, 2)
    if len(uv) > max_candidates:
        uv = uv[:: int(np.ceil(len(uv) / max_candidates))]
    return uv[farthest_point_sampling(uv, int(k))]


def scaled_px(value_px: float, width: int, reference_width: int) -> float:
    """A pixel length given at ``reference_width`` (the paper's images) for an image ``width``
    pixels wide (paper: dilation radius 100 at RELLIS-3D's 1920 px)."""
    return float(value_px) * float(width) / float(reference_width)


#: above this radius (px) :func:`disk_dilate` thresholds a distance transform instead of
#: dilating with a kernel, whose cost grows with its size (the paper's 100 px at 1920 px took
#: seconds per frame); the two differ only by pixels on the disc's rim
DILATE_KERNEL_MAX_RADIUS = 32


def disk_dilate(mask: np.ndarray, radius: float) -> np.ndarray:
    """(H, W) bool dilated by a disc of ``radius`` pixels: OpenCV's elliptic kernel up to
    :data:`DILATE_KERNEL_MAX_RADIUS`, beyond it every pixel within ``radius`` (exact Euclidean
    distance transform) of the mask."""
    import cv2

    rad = int(round(radius))
    m = np.asarray(mask, np.uint8)
    if rad <= 0:
        return m.astype(bool)
    if rad > DILATE_KERNEL_MAX_RADIUS:
        if not m.any():
            return np.zeros(m.shape, bool)
        dist = cv2.distanceTransform((m == 0).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        return dist <= rad
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * rad + 1, 2 * rad + 1))
    return cv2.dilate(m, k).astype(bool)


def choose_candidate(cand, neg_uv: np.ndarray, retrieval: str) -> int:
    """Index of the candidate the label keeps.

    ``"lowest_negative_activation"`` (paper's retrieval M*): argmin of the mean activation over
    the negative points ``neg_uv`` (N, 2), falling back to the highest score without negatives;
    ``"highest_score"``: argmax of the segmenter's own score (w/o RS, EVAA).
    """
    if retrieval == "lowest_negative_activation" and len(neg_uv):
        return int(np.argmin(cand.mean_activation(neg_uv)))
    if retrieval not in ("lowest_negative_activation", "highest_score"):
        raise ValueError(f"retrieval must be lowest_negative_activation or highest_score, got {retrieval!r}")
    return int(np.argmax(cand.scores))
