"""Cast shadows (``dataset.shadows``): how much of the sun each camera hit point sees.

One shadow ray per point toward the sun, against the same heightfield and analytic primitives
the sensors are cast against (``render.py``), so a tree's, bush's, rock's, building's or
car's shadow falls on everything behind it, itself included. Soft edges come from the sun's
angular radius ``a`` with the usual one-ray penumbra estimate: along the ray, the clearance
``c(t)`` (metres between the ray and the nearest surface) over the penumbra's half-width
``t tan a`` gives ``k = min_t c(t) / (t tan a)``; the point sees ``smoothstep((1 + k) / 2)``
of the sun (0: umbra, 1: lit, 1/2 on the geometric shadow edge). An approximation: a real disk
source would integrate, this is exact only for a single straight occluder edge.
"""

from __future__ import annotations

import numpy as np

from trav.datasets.synthetic.world import SKIP_RADIUS, World


def _smooth(k: np.ndarray) -> np.ndarray:
    x = np.clip(0.5 + 0.5 * k, 0.0, 1.0)
    return (x * x * (3 - 2 * x)).astype(np.float32)


def _heightfield_k(world: World, o: np.ndarray, s: np.ndarray, tan_a: float, max_dist: float,
                   t0: float = 0.05, dt_min: float = 0.05, dt_max: float = 1.0) -> np.ndarray:
    """(N,) penumbra ratio ``k`` against the heightfield for rays ``o`` (N, 3) + t ``s`` (3,)."""
    N = len(o)
    k = np.full(N, np.inf)
    ids = np.arange(N)
    t = np.full(N, t0)
    horiz = max(float(np.hypot(s[0], s[1])), 1e-6)
    top = float(world.height.max()) + 0.01
    skip = SKIP_RADIUS - world.cell
    while ids.size:
        p = o[ids] + t[:, None] * s
        clear = p[:, 2] - world.height_at(p[:, 0], p[:, 1])
        k[ids] = np.minimum(k[ids], clear / (t * tan_a))
        # a skip is safe (and misses no penumbra) only where the ray clears everything within
        # SKIP_RADIUS by more than the penumbra's half-width
        clear_max = p[:, 2] - world.nearest(world.height_max, p[:, 0], p[:, 1])
        safe = np.where(clear_max > t * tan_a, skip / horiz, 0.0)
        t = t + np.maximum(np.clip(0.03 * t, dt_min, dt_max), safe)
        keep = (k[ids] > -1.0) & (t < max_dist) & (p[:, 2] < top) & world.inside(p[:, 0], p[:, 1])
        ids, t = ids[keep], t[keep]
    return k


def _primitive_k(world: World, o: np.ndarray, s: np.ndarray, tan_a: float, max_dist: float) -> np.ndarray:
    """(N,) penumbra ratio ``k`` against the cylinders and spheres.

    The rays are parallel, so each primitive can only shade points whose projection onto the
    plane normal to ``s`` lies within its bounding radius plus the widest penumbra: points
    are sorted along one in-plane axis once and each primitive tests only its slice."""
    N = len(o)
    k = np.full(N, np.inf)
    prims = [("cyl", row) for row in world.cylinders] + [("sph", row) for row in world.spheres]
    if not prims or not N:
        return k
    e1 = np.cross(s, [0.0, 0.0, 1.0])
    e1 = e1 / np.linalg.norm(e1) if np.linalg.norm(e1) > 1e-9 else np.array([1.0, 0.0, 0.0])
    e2 = np.cross(s, e1)
    u, v = o @ e1, o @ e2
    order = np.argsort(u, kind="stable")
    u_s = u[order]
    margin = max_dist * tan_a
    for kind, P in prims:
        if kind == "cyl":
            cx, cy, r, z0, z1 = P[:5]
            C = np.array([cx, cy, 0.5 * (z0 + z1)])
            R = np.hypot(r, 0.5 * (z1 - z0))
        else:
            C, R = P[:3], P[3]
        cu, cv = C @ e1, C @ e2
        lo, hi = np.searchsorted(u_s, cu - R - margin), np.searchsorted(u_s, cu + R + margin, side="right")
        if lo >= hi:
            continue
        idx = order[lo:hi]
        idx = idx[np.abs(v[idx] - cv) < R + margin]
        if not idx.size:
            continue
        q = o[idx]
        if kind == "sph":
            oc = C - q
            tc = oc @ s
            dperp = np.sqrt(np.maximum((oc * oc).sum(1) - tc * tc, 0.0))
            kk = (dperp - P[3]) / (np.maximum(tc, 1e-3) * tan_a)
            kk = np.where(tc > 0.05, kk, np.inf)
        else:
            # the vertical segment of the ray between the cylinder's bottom and top planes
            sz = max(float(s[2]), 1e-6)
            ta = np.maximum((z0 - q[:, 2]) / sz, 0.05)
            tb = (z1 - q[:, 2]) / sz
            sxy = s[:2]
            txy = ((np.array([cx, cy]) - q[:, :2]) @ sxy) / max(float(sxy @ sxy), 1e-12)
            tc = np.clip(txy, ta, np.maximum(tb, ta))
            dxy = np.hypot(q[:, 0] + tc * s[0] - cx, q[:, 1] + tc * s[1] - cy)
            kk = np.where(tb > ta, (dxy - r) / (tc * tan_a), np.inf)
        k[idx] = np.minimum(k[idx], kk)
    return k


def sun_visibility(world: World, points: np.ndarray, normals: np.ndarray, sun_dir, *,
                   sun_radius_deg: float = 1.0, max_dist: float = 60.0, bias: float = 0.03) -> np.ndarray:
    """Share of the sun's disk each point sees, in [0, 1].

    Args:
        points: (N, 3) float64 world hit points. normals: (N, 3) unit world normals, turned
            toward the viewer (the ray starts ``bias`` m off the surface along it, against
            self-shadowing "acne").
        sun_dir: (3,) unit world direction toward the sun (z up). sun_radius_deg: the sun's
            angular radius (penumbra width). max_dist: metres a shadow ray travels.
    Returns:
        (N,) float32 visibility (0 in the umbra).
    """
    s = np.asarray(sun_dir, np.float64)
    s = s / np.linalg.norm(s)
    o = np.asarray(points, np.float64) + bias * np.asarray(normals, np.float64)
    tan_a = float(np.tan(np.deg2rad(max(sun_radius_deg, 1e-3))))
    k = np.minimum(_heightfield_k(world, o, s, tan_a, max_dist), _primitive_k(world, o, s, tan_a, max_dist))
    return _smooth(k)


def sun_map(world: World, T_world_cam: np.ndarray, K: np.ndarray, size: tuple[int, int], *,
            sun_radius_deg: float = 1.0, max_range: float = 60.0) -> np.ndarray:
    """(H, W) float32 direct sunlight per camera pixel, in [0, 1]: the share of the sun's disk
    the surface seen there sees (0 in a cast shadow or on a face turned from the sun), NaN
    where the ray hits nothing (sky, beyond ``max_range``). The same rays and shading test as
    ``sensors.render_camera``, for scoring predictions in and out of shadow."""
    from trav.datasets.synthetic.render import camera_rays, cast

    W, H = size
    d = camera_rays(K, size) @ T_world_cam[:3, :3].T
    hits = cast(world, T_world_cam[:3, 3], d, max_range)
    out = np.full(len(d), np.nan, np.float32)
    h = hits.hit
    n = hits.normal[h].astype(np.float64)
    n[(n * d[h]).sum(1) > 0] *= -1
    sun = np.asarray(world.light["sun_dir"], np.float64)
    vis = np.zeros(int(h.sum()), np.float32)
    lit = n @ sun > 0
    vis[lit] = sun_visibility(world, hits.point[h][lit], n[lit], sun, sun_radius_deg=sun_radius_deg)
    out[h] = vis
    return out.reshape(H, W)
