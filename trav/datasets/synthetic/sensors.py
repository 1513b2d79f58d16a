"""The two sensors: a pinhole camera (shaded, textured RGB + per-pixel class ids) and a
spinning LiDAR (x, y, z, intensity + per-point class ids), both cast with
:func:`trav.datasets.synthetic.render.cast` against the same world.
"""

from __future__ import annotations

import cv2
import numpy as np

from trav.datasets.synthetic.render import camera_rays, cast
from trav.datasets.synthetic.shadows import sun_visibility
from trav.datasets.synthetic.textures import (
    CLS,
    REFLECTIVITY,
    appearance_class,
    sky_colour,
    surface_albedo,
)
from trav.datasets.synthetic.world import World


def render_camera(world: World, T_world_cam: np.ndarray, K: np.ndarray, size: tuple[int, int],
                  rng: np.random.Generator, *, max_range: float = 60.0,
                  noise_sigma: float = 1.5, blur_sigma: float = 0.5, shadows: bool = False,
                  sun_radius_deg: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Render one camera frame.

    Args:
        T_world_cam: (4, 4) camera pose (OpenCV camera frame -> world).
        K: (3, 3) intrinsics. size: ``(W, H)``. rng: sensor-noise generator.
        max_range: metres; farther ground is drawn as haze and labelled ``void``.
        noise_sigma: per-pixel Gaussian noise (in 8-bit levels). blur_sigma: optics blur (px).
        shadows: cast shadows (``shadows.sun_visibility``, soft edges from ``sun_radius_deg``);
            off, the sun reaches every face turned toward it, as before the option existed.
    Returns:
        ``(image (H, W, 3) uint8 RGB, classes (H, W) uint8 class ids)``; sky pixels get class
        ``sky``, rays that leave the range below the horizon ``void``.
    """
    W, H = size
    light = world.light
    d = camera_rays(K, size) @ T_world_cam[:3, :3].T
    o = T_world_cam[:3, 3]
    hits = cast(world, o, d, max_range)
    col = np.empty((len(d), 3), np.float32)
    h = hits.hit
    hor = np.asarray(light["sky_horizon"], np.float32)
    if h.any():
        n = hits.normal[h]
        # primitives seen from behind never occur (closed shapes); flip heightfield normals
        # that face away from the ray (the underside of a ramp cell) for stable shading
        flip = (n * d[h]).sum(1) > 0
        n[flip] *= -1
        ph = hits.point[h]
        hag = ph[:, 2] - world.sample(world.floor, ph[:, 0], ph[:, 1])
        alb = surface_albedo(hits.cls[h], hits.inst[h], ph, n, hag)
        sun = np.asarray(light["sun_dir"], np.float32)
        lam = np.clip(n @ sun, 0.0, 1.0)[:, None]
        if shadows:
            lit = lam[:, 0] > 0  # faces turned from the sun get none anyway: no ray needed
            vis = np.zeros(len(lam), np.float32)
            vis[lit] = sun_visibility(world, ph[lit], n[lit], sun, sun_radius_deg=sun_radius_deg)
            lam = lam * vis[:, None]
        # faces toward the sky get more ambient (overcast light: almost the same for all)
        sky_amb = light.get("ambient_floor", 0.55) + light.get("ambient_tilt", 0.25) * np.clip(n[:, 2:3], 0, 1)
        shade = light["ambient"] * sky_amb * np.asarray(light["ambient_col"], np.float32) \
            + light["sun_int"] * lam * np.asarray(light["sun_col"], np.float32)
        c = alb * shade
        wet = hits.cls[h] == CLS["puddle"]
        if wet.any():  # water: mostly a mirror of the sky
            r = d[h][wet] - 2 * (d[h][wet] * n[wet]).sum(1, keepdims=True) * n[wet]
            c[wet] = 0.3 * c[wet] + 0.65 * sky_colour(r, light)
        fog = (1 - np.exp(-hits.t[h] / light["haze_dist"]))[:, None].astype(np.float32)
        col[h] = c * (1 - fog) + hor * fog
    up = ~h & (d[:, 2] > 0)
    col[up] = sky_colour(d[up], light)
    col[~h & ~up] = hor * 0.92
    img = (col.reshape(H, W, 3) * light["exposure"]).astype(np.float32)
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    img = img * 255.0 + rng.normal(0.0, noise_sigma, img.shape).astype(np.float32)
    image = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    classes = hits.cls.copy()
    classes[up] = CLS["sky"]
    classes[~h & ~up] = CLS["void"]
    return image, classes.reshape(H, W)


def lidar_rays(beams: int, vfov: tuple[float, float], azimuth_steps: int) -> np.ndarray:
    """(beams * azimuth_steps, 3) unit directions in the LiDAR frame (x fwd, y left, z up);
    beam-major order, elevations from ``vfov[1]`` (top) down to ``vfov[0]`` degrees, azimuth
    sweeping from behind (-pi) counter-clockwise."""
    el = np.deg2rad(np.linspace(vfov[1], vfov[0], beams))
    az = -np.pi + 2 * np.pi * np.arange(azimuth_steps) / azimuth_steps
    E, A = np.meshgrid(el, az, indexing="ij")
    return np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], -1).reshape(-1, 3)


def render_lidar(world: World, T_world_lidar: np.ndarray, rng: np.random.Generator, *,
                 beams: int = 32, vfov: tuple[float, float] = (-25.0, 15.0),
                 azimuth_steps: int = 1024, max_range: float = 60.0, min_range: float = 0.8,
                 range_noise: float = 0.02, dropout: float = 0.02, intensity_noise: float = 0.03,
                 water_dropout: float = 0.75, blade_share: float = 0.7,
                 body: tuple[float, float, float] | None = None,
                 lidar_height: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Scan the world from ``T_world_lidar`` (4, 4).

    Returns ``(points (M, 4) float32 x, y, z, intensity in the LiDAR frame, classes (M,)
    uint16)``; misses, returns closer than ``min_range``, beams the robot's own ``body``
    blocks and dropouts are omitted. ``body``: ``(length, width, height)`` metres of a box
    standing on the ground, centred under the LiDAR, which sits ``lidar_height`` above the
    ground on top of it (the robot's body: a real LiDAR never sees the ground under the robot,
    :func:`body_blocks`); ``None``: no body. Intensity
    is ``reflectivity(class) * |cos(incidence)| + noise`` in [0, 1]; water mostly drops the
    beam (specular) or returns weakly; range noise is Gaussian along the beam. In tall grass
    (class ``tall_grass``) a ``blade_share`` of the beams return from a blade 0.2-0.5 m above
    the ground instead (:func:`_blade_returns`), the rest pass through to the ground.
    """
    d_l = lidar_rays(beams, vfov, azimuth_steps)
    R, o = T_world_lidar[:3, :3], T_world_lidar[:3, 3]
    hits = cast(world, o, d_l @ R.T, max_range)
    keep = hits.hit & (hits.t > min_range)
    if body is not None:  # no rng draw: the noise streams stay aligned with the rays
        keep &= ~body_blocks(d_l, hits.t, body, lidar_height)
    keep &= rng.random(len(d_l)) >= dropout
    water = hits.cls == CLS["puddle"]
    keep &= ~(water & (rng.random(len(d_l)) < water_dropout))
    r = hits.t[keep] + rng.normal(0.0, range_noise, int(keep.sum()))
    pts = d_l[keep] * r[:, None]
    cls = hits.cls[keep]
    cos_inc = np.abs((hits.normal[keep] * (d_l[keep] @ R.T)).sum(1))
    # a camouflaged obstacle reflects like the ground it imitates (only geometry differs)
    inten = REFLECTIVITY[appearance_class(cls, hits.inst[keep])[0]] * (0.35 + 0.65 * cos_inc) + rng.normal(0.0, intensity_noise, len(cls))
    out = np.concatenate([pts, np.clip(inten, 0, 1)[:, None]], 1).astype(np.float32)
    tg = cls == CLS["tall_grass"]
    if tg.any():  # never in a world without tall grass: its rng stream stays as it was
        out[tg, :3] = _blade_returns(world, T_world_lidar, out[tg, :3], rng, blade_share)
    return out, cls.astype(np.uint16)


def body_blocks(d: np.ndarray, t_hit: np.ndarray, body: tuple[float, float, float],
                lidar_height: float) -> np.ndarray:
    """(M,) bool: the ray from the LiDAR along ``d`` (M, 3) unit directions (LiDAR frame)
    enters the robot's body box before its hit at range ``t_hit`` (M,) (``inf`` for a miss).

    The box (``body`` = length along x, width along y, height, metres) stands on the ground
    under the LiDAR: ``|x| <= L/2, |y| <= W/2, -lidar_height <= z <= height - lidar_height``
    in the LiDAR frame (the synthetic robot's LiDAR sits over its base's centre, its axes the
    base's). A slab test, vectorised over the rays."""
    L, W, H = (float(v) for v in body)
    if not 0 < H < lidar_height:
        raise ValueError(f"the robot body's height must be in (0, lidar_height={lidar_height}) m: the LiDAR sits on top, got {H}")
    lo = np.array([-L / 2, -W / 2, -lidar_height])
    hi = np.array([L / 2, W / 2, H - lidar_height])
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1, t2 = lo * inv, hi * inv  # the origin (0) lies strictly inside the x / y slabs
    t_in = np.nan_to_num(np.minimum(t1, t2), nan=-np.inf).max(1)
    t_out = np.nan_to_num(np.maximum(t1, t2), nan=np.inf).min(1)
    return (t_out >= np.maximum(t_in, 0.0)) & (t_in < np.where(np.isfinite(t_hit), t_hit, np.inf))


def _blade_returns(world: World, T_world_lidar: np.ndarray, pts: np.ndarray, rng: np.random.Generator,
                   share: float) -> np.ndarray:
    """Move a ``share`` of the ground returns in tall grass onto a blade 0.2-0.5 m above the
    ground: back along the beam to where it passes that high (``pts`` (M, 3) LiDAR frame).
    A return keeps the ground where the blade's spot would leave the patch."""
    R, o = T_world_lidar[:3, :3], T_world_lidar[:3, 3]
    m = len(pts)
    h = rng.uniform(0.2, 0.5, m)
    take = rng.random(m) < share
    r = np.linalg.norm(pts, axis=1)
    d = pts / np.maximum(r, 1e-6)[:, None]
    down = np.maximum(-(d @ R.T)[:, 2], 0.05)  # grazing beams: at most 20 x the height back
    r_b = r - h / down
    pw = o + (r_b[:, None] * d) @ R.T
    ok = take & (r_b > 0.8) & (world.nearest(world.cls, pw[:, 0], pw[:, 1]) == CLS["tall_grass"])
    out = pts.copy()
    out[ok] = d[ok] * r_b[ok, None]
    return out
