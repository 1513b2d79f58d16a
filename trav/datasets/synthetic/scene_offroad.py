"""Off-road trail (RELLIS-3D-like): a dirt trail over uneven, sloping terrain through short
grass, with mud patches on the trail, puddles, bushes, trees, rocks and logs.

Paper cases: puddles are flat but not traversable (appearance tells); bushes look like the
grass around them but stand up, and low rocks and logs are dirt/grass-coloured obstacles
(geometry tells); trees and bushes occlude; short grass either side of the trail is
traversable ground the robot never drove on.
"""

from __future__ import annotations

import cv2
import numpy as np

from trav.datasets.synthetic.drive import Route
from trav.datasets.synthetic.scene_parts import add_tree, fbm_grid, patch_coords, scatter, terrain
from trav.datasets.synthetic.textures import CLS, fbm
from trav.datasets.synthetic.world import World, dome, lying_cylinder


def _smooth_raster(a: np.ndarray, cell: float, sigma_m: float) -> np.ndarray:
    """Gaussian blur of a big raster, done at 10x lower resolution (it is only low-pass)."""
    small = cv2.resize(a, (a.shape[1] // 10, a.shape[0] // 10), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), sigma_m / (10 * cell))
    return cv2.resize(small, (a.shape[1], a.shape[0]), interpolation=cv2.INTER_LINEAR)


def build(world: World, rng: np.random.Generator, route: Route, X, Y, S, D) -> None:
    """Fill ``world`` with an off-road trail scene along ``route``."""
    off = rng.uniform(0, 100)
    A = np.abs(D)
    g = terrain(X, Y, [(2.5, 45.0), (0.3, 8.0), (0.03, 1.2), (0.008, 0.25)], off)
    g += 0.01 * np.clip(A - 10, 0, None) ** 1.5  # the valley sides rise away from the trail
    # the trail itself is graded: blend the terrain toward its low-passed version
    half = rng.uniform(1.3, 1.9)
    edge = half + 0.5 * fbm_grid(X, Y, 4.0, octaves=3, offset=off + 5)
    w = np.clip((A - edge) / 2.5, 0, 1).astype(np.float32)
    g = w * g + (1 - w) * _smooth_raster(g, world.cell, 3.0)
    g -= 0.04 * np.clip(1 - (D / half) ** 2, 0, 1)  # slightly hollowed trail bed
    world.ground[:] = g
    cls = np.where(A < edge, CLS["dirt"], CLS["grass"]).astype(np.uint8)
    inst = (np.clip(fbm_grid(X, Y, 10.0, octaves=2, offset=off + 9) * 2 + 2, 0, 3.99)).astype(np.uint8)
    # mud: low spots of a noise field on the trail (traversable, may be driven through)
    mud = (A < edge - 0.1) & (fbm_grid(X, Y, 3.5, octaves=3, offset=off + 21) > 0.32)
    cls[mud] = CLS["mud"]
    h = g - 0.01 * mud
    world.height[:] = h
    world.cls[:] = cls
    world.inst[:] = inst
    world.start_objects()
    s0, s1 = float(S.min()) + 3, float(S.max()) - 3
    R = float(A.max())
    # puddles: flat water slightly below the terrain, on the trail's margins and in the grass
    ps, pd = scatter(rng, route, 14, (s0, s1), [(-half - 2.0, -half + 0.8), (half - 0.8, half + 2.0),
                                                (-8, -2.5), (2.5, 8)], clearance=1.3, min_gap=3)
    for s, d in zip(ps, pd, strict=True):
        x, y = route.to_world(s, d)
        rx, ry = rng.uniform(0.5, 1.2), rng.uniform(0.35, 0.8)
        wwin = world.window(float(x), float(y), rx + 0.1)
        if wwin is None:
            continue
        sl, Xw, Yw = wwin
        yaw = float(route.heading(s)) + rng.uniform(-0.4, 0.4)
        u, v = patch_coords(Xw, Yw, x, y, yaw, rx, ry)
        rough = 0.25 * fbm(Xw, Yw, 0.5, octaves=2, offset=off + s)
        m = (u * u + v * v) * (1 + rough) < 1
        if not m.any():
            continue
        level = float(world.height[sl][m].min()) - 0.02
        world.height[sl][m] = level
        world.floor[sl][m] = level
        world.cls[sl][m] = CLS["puddle"]
    # bushes: grass-coloured domes, some right at the trail edge, many in the grass
    n_b = int(rng.integers(30, 45))
    bs, bd = scatter(rng, route, n_b, (s0, s1), [(-14, -half - 0.3), (half + 0.3, 14)], clearance=1.6, min_gap=1.5)
    for s, d in zip(bs, bd, strict=True):
        x, y = route.to_world(s, d)
        r = rng.uniform(0.4, 1.3)
        rough = lambda dx, dy, o=rng.uniform(0, 99): 0.35 * fbm(dx, dy, 0.6, octaves=2, offset=o)  # noqa: E731
        prof = dome(r, r * rng.uniform(0.7, 1.1), r * rng.uniform(0.6, 1.1), yaw=rng.uniform(0, 3.14),
                    power=0.45, rough=rough)
        world.add_bump(float(x), float(y), 1.6 * r, prof, CLS["bush"], int(rng.integers(0, 4)))
    # rocks: mostly low (10-35 cm), dirt-grey; some on the trail margin
    n_r = int(rng.integers(20, 32))
    rs, rd = scatter(rng, route, n_r, (s0, s1), [(-10, 10)], clearance=1.2, min_gap=1.0)
    for s, d in zip(rs, rd, strict=True):
        x, y = route.to_world(s, d)
        r = rng.uniform(0.2, 0.7)
        hgt = min(r * rng.uniform(0.4, 0.8), 0.45)
        prof = dome(r, r * rng.uniform(0.6, 1.0), hgt, yaw=rng.uniform(0, 3.14), power=0.6)
        world.add_bump(float(x), float(y), 1.1 * r, prof, CLS["rock"], int(rng.integers(0, 4)))
    # logs lying in the grass and across the trail's edge
    ls, ld = scatter(rng, route, int(rng.integers(5, 9)), (s0, s1), [(-9, -half + 0.5), (half - 0.5, 9)],
                     clearance=2.6, min_gap=3.0)
    for s, d in zip(ls, ld, strict=True):
        x, y = route.to_world(s, d)
        L = rng.uniform(1.5, 3.5)
        yaw = float(route.heading(s)) + rng.uniform(-0.5, 0.5) + (np.pi / 2 if rng.random() < 0.3 else 0)
        if np.pi / 2 > abs(yaw - float(route.heading(s))) > 0.7:
            L = min(L, 2 * (abs(d - route.robot_offset(s)) - 1.2))  # keep its end off the path
        if L < 0.8:
            continue
        world.add_bump(float(x), float(y), L / 2 + 0.4, lying_cylinder(L, rng.uniform(0.12, 0.22), yaw),
                       CLS["log"], int(rng.integers(0, 4)))
    # trees: scattered near the trail, denser further out (the treeline in the background)
    ts, td = scatter(rng, route, int(rng.integers(14, 22)), (s0, s1), [(-14, -4), (4, 14)], clearance=3.0, min_gap=3)
    fs, fd = scatter(rng, route, int(rng.integers(40, 60)), (s0 - 20, s1 + 20), [(-R, -15), (15, R)],
                     clearance=5.0, min_gap=3.5)
    for s, d in zip(np.concatenate([ts, fs]), np.concatenate([td, fd]), strict=True):
        x, y = route.to_world(s, d)
        if world.inside(np.array([x]), np.array([y]))[0]:
            add_tree(world, rng, float(x), float(y), scale=rng.uniform(0.9, 1.5))
