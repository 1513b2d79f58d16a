"""Robot footprints of the future trajectory, in the current image and in the current BEV.

Paper Sec. III-A-1: the LiDAR position of each future frame ``i`` is dropped by the sensor
height ``h`` along world z, ``p'_i = (x, y, z - h)``, and the footprint is the disc of radius
``r`` around it in the world xoy plane; the labelled footprint is the union over the ``n``
future poses. We also fill the *capsule* between consecutive discs (the convex hull of two
equal discs = the discs plus the quad joining their tangent points), so the swept path stays
continuous when poses are far apart (fast driving, low pose rate).

Polygons are built in the world frame and taken to the current frame with
``T_lidar_world = inv(T_world_lidar)``; the image mask then goes LiDAR -> camera
(``calib.T_cam_lidar``), is clipped against the plane ``z_cam = near`` (and, for a distorted
lens, against the lens model's field of view, :func:`trav.geometry.projection.fov_radius`)
and projected with ``K`` and the lens model; the BEV mask takes the xy of the same polygons in
the current geometry frame.

**Base frame.** With ``T_base_lidar`` (a gravity-aligned robot base frame, origin on the ground
under the robot, :class:`trav.data.Calib`), the footprint centre of a pose is the base origin
at that pose, ``T_world_lidar @ inv(T_base_lidar) @ 0`` (no ``h`` needed; a tilted LiDAR
does not shift it), and the BEV is drawn in the current base frame. Without it, the centre is
the LiDAR position dropped by ``h`` along world z (the paper's rule) and the BEV is the
current LiDAR frame's xy.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from trav.data import Calib
from trav.geometry.projection import fov_radius, project_camera_points
from trav.geometry.transforms import invert_se3, transform_points

# cv2.fillPoly fixed-point precision: coordinates are given in 1/2**_SHIFT pixel units so the
# polygon edges are sub-pixel accurate (a pixel is set when its centre is inside).
_SHIFT = 4
_COORD_LIMIT = 1e6  # px; keeps fixed-point coordinates inside int32 for extreme vertices


def footprint_centres(poses_world_lidar: np.ndarray, h: float,
                      T_base_lidar: np.ndarray | None = None) -> np.ndarray:
    """(n, 4, 4) ``T_world_lidar`` -> (n, 3) float64 world ground points: ``(x, y, z - h)`` of
    the LiDAR position, or, with ``T_base_lidar`` (4, 4), the base frame's origin at each pose
    (module docstring; ``h`` is then unused)."""
    P = np.asarray(poses_world_lidar, dtype=np.float64).reshape(-1, 4, 4)
    if T_base_lidar is not None:
        return (P @ invert_se3(np.asarray(T_base_lidar, np.float64)))[:, :3, 3].copy()
    c = P[:, :3, 3].copy()
    c[:, 2] -= h
    return c


def footprint_polygons(centres: np.ndarray, r: float, n_sides: int = 16) -> list[np.ndarray]:
    """World-frame footprint polygons: one ``n_sides``-gon per disc (vertices on the circle of
    radius ``r`` in the horizontal plane through the centre) and one quad per consecutive pair
    of distinct centres (the rectangle between the discs' tangent lines).

    Args:
        centres: (n, 3) world ground points (see :func:`footprint_centres`).
    Returns:
        list of (V, 3) float64 planar convex polygons (V = ``n_sides`` or 4).
    """
    c = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    if len(c) == 0:
        return []
    th = np.linspace(0.0, 2 * np.pi, n_sides, endpoint=False)
    ring = np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], axis=1) * r  # (V, 3)
    discs = c[:, None, :] + ring[None]  # (n, V, 3)
    polys = list(discs)
    if len(c) > 1:
        d = c[1:, :2] - c[:-1, :2]
        length = np.linalg.norm(d, axis=1)
        keep = length > 1e-6
        perp = np.zeros((len(d), 3))
        perp[keep, 0] = -d[keep, 1] / length[keep]
        perp[keep, 1] = d[keep, 0] / length[keep]
        perp *= r
        a, b = c[:-1], c[1:]
        quads = np.stack([a + perp, b + perp, b - perp, a - perp], axis=1)  # (n-1, 4, 3)
        polys.extend(quads[keep])
    return polys


def clip_polygon_plane(poly: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Sutherland–Hodgman clip of one (V, 3) polygon against the half-space
    ``normal . p >= offset``.

    Vectorised over the polygon's edges: for each edge ``v_k -> v_{k+1}`` we emit ``v_k`` if it
    is inside and the crossing point if the edge crosses the plane, in order.
    Returns (V', 3), V' <= V + 1 (V' = 0: fully outside).
    """
    v = np.asarray(poly, dtype=np.float64)
    if len(v) == 0:
        return v.reshape(0, 3)
    d = v @ np.asarray(normal, np.float64) - offset
    inside = d >= 0
    if inside.all():
        return v
    if not inside.any():
        return np.zeros((0, 3))
    w = np.roll(v, -1, axis=0)
    dw = np.roll(d, -1)
    cross = inside != (dw >= 0)
    t = d / np.where(cross, d - dw, 1.0)  # only crossing edges are used
    x = v + t[:, None] * (w - v)
    cand = np.stack([v, x], axis=1).reshape(-1, 3)  # v0, x0, v1, x1, ...
    take = np.stack([inside, cross], axis=1).ravel()
    return cand[take]


def clip_polygon_near(poly_cam: np.ndarray, near: float) -> np.ndarray:
    """Clip one camera-frame polygon (V, 3) against the half-space z >= near."""
    out = clip_polygon_plane(poly_cam, np.array([0.0, 0.0, 1.0]), near)
    if len(out) and not np.array_equal(out, poly_cam):
        out[:, 2] = np.maximum(out[:, 2], near)  # crossing points exactly on the plane
    return out


def fov_cone_planes(rmax: float, sides: int = 32) -> np.ndarray:
    """(sides, 3) inward normals of the planes (through the camera centre) of a polygonal cone
    inscribed in the circular field of view ``sqrt(x^2 + y^2) / z <= rmax``."""
    phi = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    a = np.stack([rmax * np.cos(phi), rmax * np.sin(phi), np.ones_like(phi)], axis=1)
    n = np.cross(a, np.roll(a, -1, axis=0))
    n *= np.sign(n[:, 2:3])  # inward: the optical axis (0, 0, 1) is inside
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def clip_polygon_fov(poly_cam: np.ndarray, rmax: float, sides: int = 32) -> np.ndarray:
    """Clip a camera-frame polygon (z > 0) to the lens model's field of view (a polygonal cone
    inscribed in ``r <= rmax``, :func:`fov_cone_planes`); ``inf`` returns it unchanged."""
    if not np.isfinite(rmax):
        return poly_cam
    out = np.asarray(poly_cam, np.float64)
    for n in fov_cone_planes(rmax, sides):
        out = clip_polygon_plane(out, n, 0.0)
        if len(out) < 3:
            return np.zeros((0, 3))
    return out


def _densify(poly: np.ndarray, k: int) -> np.ndarray:
    """Split each edge of a closed polygon into ``k`` pieces (so distorted edges bend)."""
    w = np.roll(poly, -1, axis=0)
    t = (np.arange(k) / k)[None, :, None]
    return (poly[:, None] + t * (w - poly)[:, None]).reshape(-1, poly.shape[1])


def _fill(mask: np.ndarray, polys_px: list[np.ndarray]) -> None:
    """Fill (V, 2) float pixel polygons ``(x=col, y=row)`` into ``mask`` (uint8) in place.

    cv2.fillPoly also sets the pixels its outline touches, so the filled area is inclusive of
    the boundary (at most about one pixel / cell wider than the exact polygon)."""
    for p in polys_px:
        if len(p) < 3 or not np.isfinite(p).all():
            continue
        q = np.rint(np.clip(p, -_COORD_LIMIT, _COORD_LIMIT) * (1 << _SHIFT)).astype(np.int32)
        cv2.fillPoly(mask, [q.reshape(-1, 1, 2)], 1, lineType=cv2.LINE_8, shift=_SHIFT)


def footprint_image_mask(
    T_world_lidar: np.ndarray,
    future_poses: np.ndarray,
    calib: Calib,
    *,
    h: float,
    r: float,
    n_sides: int = 16,
    near: float = 0.1,
    densify: int = 8,
) -> np.ndarray:
    """Union of the future footprints (discs + capsules) rendered into the current image.

    Args:
        T_world_lidar: (4, 4) pose of the current frame.
        future_poses: (n, 4, 4) ``T_world_lidar`` of the footprint frames (e.g.
            ``Sequence.future_poses(i, n)``, which starts with the current pose).
        calib: the camera (``K``, lens model, ``T_cam_lidar``, ``image_size``; with
            ``T_base_lidar`` the footprint centres are the base origins, module docstring).
        h: sensor height above the ground (metres; unused with ``calib.T_base_lidar``);
            r: footprint radius (metres).
        n_sides: vertices per disc polygon. near: camera near plane (metres) for clipping.
        densify: with ``calib.dist`` set, each clipped edge is split into this many pieces
            before projection so that straight world edges bend like the distorted image.

    Returns:
        (H, W) bool mask, True on footprint pixels.
    """
    W, H = calib.image_size
    mask = np.zeros((H, W), np.uint8)
    centres = footprint_centres(future_poses, h, calib.T_base_lidar)
    T_cam_world = calib.T_cam_lidar @ invert_se3(np.asarray(T_world_lidar, dtype=np.float64))
    rmax = fov_radius(calib)
    distorted = calib.dist is not None or calib.is_fisheye
    px = []
    for poly in footprint_polygons(centres, r, n_sides):
        pc = clip_polygon_fov(clip_polygon_near(transform_points(T_cam_world, poly), near), rmax)
        if len(pc) < 3:
            continue  # entirely behind the camera or outside the field of view
        if distorted and densify > 1:
            pc = _densify(pc, densify)
        px.append(project_camera_points(pc, calib))
    _fill(mask, px)
    return mask.astype(bool)


@dataclass
class BevGrid:
    """A bird's-eye-view grid in the CURRENT geometry frame: the base frame where the
    calibration gives ``T_base_lidar``, else the LiDAR frame (x forward, y left, metres).

    Convention: ``row`` indexes x (row 0 = ``x_range[0]``, the rearmost strip, increasing
    forward) and ``col`` indexes y (col 0 = ``y_range[0]``, the rightmost strip, increasing to
    the left). Cell ``(row, col)`` covers ``[x0 + row*res, x0 + (row+1)*res) x
    [y0 + col*res, y0 + (col+1)*res)``. To view it like a map with forward up, flip rows
    (``mask[::-1, ::-1]`` puts forward up and left on the left).
    """

    x_range: tuple[float, float] = (-10.0, 40.0)
    y_range: tuple[float, float] = (-25.0, 25.0)
    resolution: float = 0.2

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)`` = (cells along x, cells along y)."""
        rows = int(np.ceil((self.x_range[1] - self.x_range[0]) / self.resolution - 1e-9))
        cols = int(np.ceil((self.y_range[1] - self.y_range[0]) / self.resolution - 1e-9))
        return rows, cols

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 2+) LiDAR-frame ``x, y`` -> ``(rows (N,) int64, cols (N,) int64, inside (N,) bool)``;
        rows/cols are clipped into the grid, ``inside`` tells which points really fall in it."""
        xy = np.asarray(xy, dtype=np.float64)
        rf = np.floor((xy[:, 0] - self.x_range[0]) / self.resolution)
        cf = np.floor((xy[:, 1] - self.y_range[0]) / self.resolution)
        R, C = self.shape
        inside = np.isfinite(rf) & np.isfinite(cf) & (rf >= 0) & (rf < R) & (cf >= 0) & (cf < C)
        rows = np.clip(np.nan_to_num(rf, nan=0.0), 0, R - 1).astype(np.int64)
        cols = np.clip(np.nan_to_num(cf, nan=0.0), 0, C - 1).astype(np.int64)
        return rows, cols, inside

    def to_cell_coords(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) LiDAR ``x, y`` -> (N, 2) float ``(col, row)`` with cell centres at integers
        (the ``(x, y)`` point order cv2 drawing functions expect)."""
        xy = np.asarray(xy, dtype=np.float64)
        col = (xy[:, 1] - self.y_range[0]) / self.resolution - 0.5
        row = (xy[:, 0] - self.x_range[0]) / self.resolution - 0.5
        return np.stack([col, row], axis=1)


def footprint_bev_mask(
    T_world_lidar: np.ndarray,
    future_poses: np.ndarray,
    grid: BevGrid,
    *,
    h: float,
    r: float,
    n_sides: int = 16,
    T_base_lidar: np.ndarray | None = None,
) -> np.ndarray:
    """Union of the future footprints (discs + capsules) in the current BEV grid.

    The world polygons are mapped into the current geometry frame (``T_base_lidar @
    T_lidar_world @ p``, the LiDAR frame without ``T_base_lidar``) and their xy are rasterised
    (a tilted LiDAR frame sees the discs as ellipses, as the image does; the base frame, being
    gravity-aligned, sees them round).

    Returns:
        (rows, cols) bool mask in :class:`BevGrid` convention.
    """
    mask = np.zeros(grid.shape, np.uint8)
    centres = footprint_centres(future_poses, h, T_base_lidar)
    T_geo_world = invert_se3(np.asarray(T_world_lidar, dtype=np.float64))
    if T_base_lidar is not None:
        T_geo_world = np.asarray(T_base_lidar, np.float64) @ T_geo_world
    px = [
        grid.to_cell_coords(transform_points(T_geo_world, p)[:, :2])
        for p in footprint_polygons(centres, r, n_sides)
    ]
    _fill(mask, px)
    return mask.astype(bool)


def points_in_mask_bev(points: np.ndarray, grid: BevGrid, mask: np.ndarray) -> np.ndarray:
    """(N, 3+) points in the grid's frame -> (N,) bool: the point's xy cell is inside ``grid`` and set in
    ``mask`` ((rows, cols) bool, e.g. from :func:`footprint_bev_mask`)."""
    pts = np.asarray(points)
    rows, cols, inside = grid.index(pts[:, :2])
    return inside & np.asarray(mask, bool)[rows, cols]
