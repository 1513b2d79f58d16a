"""Vectorised ray casting of a :class:`~trav.datasets.synthetic.world.World`: the pinhole
camera and the spinning LiDAR share :func:`cast`, so what one sensor sees the other sees.

Rays are in the world frame (z up). The heightfield is marched with an adaptive step
``dt = clip(rel_step * t, dt_min, dt_max)`` that also skips ahead wherever the ray is above
the max-filtered height raster (``World.height_max``), and every bracketed surface crossing is
refined by bisection so curbs and steps stay sharp. Analytic primitives (vertical cylinders,
spheres) are intersected in closed form first and shorten each ray's march.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trav.datasets.synthetic.world import SKIP_RADIUS, World


@dataclass
class Hits:
    """Per-ray cast results for N rays (``hit`` False: nothing within range)."""

    t: np.ndarray       # (N,) float64 distance along the unit ray (inf where no hit)
    hit: np.ndarray     # (N,) bool
    point: np.ndarray   # (N, 3) float64 world hit point (garbage where not hit)
    normal: np.ndarray  # (N, 3) float32 unit world normal
    cls: np.ndarray     # (N,) uint8 class id (0 where not hit)
    inst: np.ndarray    # (N,) uint8 appearance index


def _azimuth_ranges(az_sorted: np.ndarray, a: float, half: float) -> list[slice]:
    """Index ranges of sorted azimuths within ``a +- half`` (radians), wrapping at +-pi."""
    if half >= np.pi:
        return [slice(0, len(az_sorted))]
    lo, hi = a - half, a + half
    parts = [(lo, hi)]
    if lo < -np.pi:
        parts = [(-np.pi, hi), (lo + 2 * np.pi, np.pi)]
    elif hi > np.pi:
        parts = [(lo, np.pi), (-np.pi, hi - 2 * np.pi)]
    return [slice(int(np.searchsorted(az_sorted, x0)), int(np.searchsorted(az_sorted, x1, side="right")))
            for x0, x1 in parts]


def _primitives(world: World, o: np.ndarray, d: np.ndarray, tmax: float):
    """Nearest analytic-primitive hit per ray: (t (N,), normal (N, 3), cls (N,), inst (N,)).

    Rays are sorted by azimuth once; each primitive (a loop over objects, not rays) is tested
    only against the rays inside its angular half-width ``asin(r / distance)``, which keeps
    360-degree LiDAR scans cheap."""
    N = len(d)
    t_best = np.full(N, np.inf)
    nrm = np.zeros((N, 3), np.float32)
    cls = np.zeros(N, np.uint8)
    inst = np.zeros(N, np.uint8)
    az = np.arctan2(d[:, 1], d[:, 0])
    order = np.argsort(az, kind="stable")
    az_s = az[order]
    prims = [("cyl", row) for row in world.cylinders] + [("sph", row) for row in world.spheres]
    for kind, P in prims:
        L = float(np.hypot(P[0] - o[0], P[1] - o[1]))
        r = P[2] if kind == "cyl" else P[3]
        if L > tmax + r:
            continue
        half = np.pi if L <= r + 0.05 else float(np.arcsin(min(r / L, 1.0))) + 1e-3
        idx = np.concatenate([order[sl] for sl in _azimuth_ranges(az_s, float(np.arctan2(P[1] - o[1], P[0] - o[0])), half)])
        if idx.size == 0:
            continue
        dd = d[idx]
        if kind == "cyl":
            ox, oy = o[0] - P[0], o[1] - P[1]
            a = dd[:, 0] ** 2 + dd[:, 1] ** 2
            b = dd[:, 0] * ox + dd[:, 1] * oy
            disc = b * b - a * (ox * ox + oy * oy - r * r)
            with np.errstate(invalid="ignore", divide="ignore"):
                t = (-b - np.sqrt(disc)) / a
            z = o[2] + t * dd[:, 2]
            ok = (disc > 0) & (t > 0.05) & (z >= P[3]) & (z <= P[4])
        else:
            oc = o - P[:3]
            b = dd @ oc
            disc = b * b - (oc @ oc - r * r)
            with np.errstate(invalid="ignore"):
                t = -b - np.sqrt(disc)
            ok = (disc > 0) & (t > 0.05)
        ok &= t < t_best[idx]
        if not ok.any():
            continue
        j, tj = idx[ok], t[ok]
        hp = o + tj[:, None] * d[j]
        if kind == "cyl":
            n = np.concatenate([(hp[:, :2] - P[:2]) / r, np.zeros((len(j), 1))], 1)
            cls[j], inst[j] = P[5], P[6]
        else:
            n = (hp - P[:3]) / r
            cls[j], inst[j] = P[4], P[5]
        t_best[j], nrm[j] = tj, n
    return t_best, nrm, cls, inst


def march_heightfield(world: World, o: np.ndarray, d: np.ndarray, tmax: np.ndarray, *,
                      t0: float = 0.2, rel_step: float = 0.03, dt_min: float = 0.05,
                      dt_max: float = 0.3, refine: int = 7) -> np.ndarray:
    """First crossing of each ray ``o + t d`` below the heightfield, within ``tmax``.

    Args:
        o: (3,) world origin shared by all rays. d: (N, 3) unit directions. tmax: (N,) float64.
    Returns:
        (N,) float64 ``t`` of the surface crossing (bisection-refined), inf where none.
    """
    N = len(d)
    out = np.full(N, np.inf)
    ids = np.arange(N)
    dx, dy, dz = d[:, 0].copy(), d[:, 1].copy(), d[:, 2].copy()
    tm = tmax.astype(np.float64).copy()
    t = np.full(N, t0)
    horiz = np.maximum(np.hypot(dx, dy), 1e-6)
    skip = SKIP_RADIUS - world.cell  # nearest-cell lookup costs up to one cell of the radius
    lo_all, hi_all, id_all = [], [], []
    while ids.size:
        px, py, pz = o[0] + t * dx, o[1] + t * dy, o[2] + t * dz
        clear = pz - world.nearest(world.height_max, px, py)
        safe = np.where(clear > 0, np.minimum(skip / horiz, clear / np.maximum(-dz, 1e-6)), 0.0)
        step = np.maximum(np.clip(rel_step * t, dt_min, dt_max), safe)
        tn = t + step
        qx, qy, qz = o[0] + tn * dx, o[1] + tn * dy, o[2] + tn * dz
        below = qz < world.height_at(qx, qy)
        gone = (tn > tm) | ((dz >= 0) & (qz > world.z_top)) | ~world.inside(qx, qy)
        crossed = below & (tn <= tm + dt_max) & world.inside(qx, qy)
        if crossed.any():
            lo_all.append(t[crossed])
            hi_all.append(tn[crossed])
            id_all.append(ids[crossed])
        keep = ~(crossed | gone)
        ids, dx, dy, dz, tm, horiz = ids[keep], dx[keep], dy[keep], dz[keep], tm[keep], horiz[keep]
        t = tn[keep]
    if not id_all:
        return out
    lo, hi, ii = np.concatenate(lo_all), np.concatenate(hi_all), np.concatenate(id_all)
    dd = d[ii]
    for _ in range(refine):
        mid = 0.5 * (lo + hi)
        p = o + mid[:, None] * dd
        under = p[:, 2] < world.height_at(p[:, 0], p[:, 1])
        hi = np.where(under, mid, hi)
        lo = np.where(under, lo, mid)
    out[ii] = hi
    return out


def cast(world: World, o: np.ndarray, d: np.ndarray, max_range: float, **march_kw) -> Hits:
    """Cast N rays from the shared world origin ``o`` (3,) along unit ``d`` (N, 3)."""
    o = np.asarray(o, np.float64)
    d = np.asarray(d, np.float64)
    t_p, n_p, c_p, i_p = _primitives(world, o, d, max_range)
    t_h = march_heightfield(world, o, d, np.minimum(t_p, max_range), **march_kw)
    use_h = t_h <= t_p
    t = np.where(use_h, t_h, t_p)
    hit = np.isfinite(t) & (t <= max_range)
    t = np.where(hit, t, np.inf)
    p = o + np.where(hit, t, 0.0)[:, None] * d
    normal = n_p.copy()
    cls, inst = c_p.copy(), i_p.copy()
    hh = hit & use_h
    if hh.any():
        cls[hh], inst[hh] = world.class_at(p[hh, 0], p[hh, 1], p[hh, 2])
        normal[hh] = world.normal_at(p[hh, 0], p[hh, 1])
    cls[~hit], inst[~hit] = 0, 0
    return Hits(t=t, hit=hit, point=p, normal=normal, cls=cls, inst=inst)


def camera_rays(K: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H*W, 3) float64 unit ray directions in the OpenCV camera frame, one per pixel centre
    (row-major: pixel ``(u=col, v=row)`` is ray ``v * W + u``)."""
    W, H = size
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    pix = np.stack([u.ravel(), v.ravel(), np.ones(W * H)], 1)
    rays = pix @ np.linalg.inv(K).T
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)
