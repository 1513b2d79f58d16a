"""Urban street (KITTI-360-like): asphalt road with lane paint, curbs 5-15 cm high, grass
verges and raised sidewalks on both sides, parked cars in the parking lanes, lamp poles and
street trees, building walls with gaps.

Paper cases: the raised sidewalk and grass verge are flat but not traversable (curb height or
appearance tells), curbs are low obstacles that look like the pavement around them, parked
cars and trees occlude, and the whole road width beyond the robot is traversable.
"""

from __future__ import annotations

import numpy as np

from trav.datasets.synthetic.drive import Route
from trav.datasets.synthetic.scene_parts import add_tree, terrain
from trav.datasets.synthetic.textures import CLS
from trav.datasets.synthetic.world import World, rounded_box


def _segments(rng: np.random.Generator, s0: float, s1: float, length: tuple[float, float],
              gap: tuple[float, float], p_gap: float) -> np.ndarray:
    """Consecutive (start, end) intervals along s: blocks separated by occasional gaps."""
    out, s = [], s0 + rng.uniform(-5, 0)
    while s < s1:
        L = rng.uniform(*length)
        out.append((s, s + L))
        s += L + (rng.uniform(*gap) if rng.random() < p_gap else rng.uniform(0.0, 0.4))
    return np.array(out)


def _lookup(segs: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which segment each S falls in: (index (...) int, inside (...) bool)."""
    i = np.clip(np.searchsorted(segs[:, 0], S, side="right") - 1, 0, len(segs) - 1)
    return i, (S >= segs[i, 0]) & (S < segs[i, 1])


def build(world: World, rng: np.random.Generator, route: Route, X, Y, S, D) -> None:
    """Fill ``world`` (rasters and primitives) with an urban street along ``route``."""
    g = 0.004 * (X - X.min()) + terrain(X, Y, [(0.25, 60.0), (0.004, 0.8)], rng.uniform(0, 100))
    road_half = rng.uniform(4.2, 5.2)
    A, left = np.abs(D), D > 0
    # per side (left, right): curb height, grass-verge width (sometimes none), sidewalk width
    ch2 = rng.uniform(0.05, 0.15, 2)
    vg2 = [0.0 if rng.random() < 0.35 else rng.uniform(0.8, 1.8) for _ in range(2)]
    wk2 = rng.uniform(2.2, 3.6, 2)
    curb_h = np.where(left, *ch2).astype(np.float32)
    curb_w = 0.15
    verge = np.where(left, *vg2)
    walk = np.where(left, *wk2)
    e_curb = road_half + curb_w
    e_verge = e_curb + verge
    e_walk = e_verge + walk
    camber = -0.03 * np.clip(A / road_half, 0, 1) ** 2
    world.ground[:] = g
    h = g + np.where(A < road_half, camber, curb_h)
    cls = np.full(g.shape, CLS["road"], np.uint8)
    cls[(A >= road_half) & (A < e_curb)] = CLS["curb"]
    cls[(A >= e_curb) & (A < e_verge)] = CLS["grass"]
    h = np.where((A >= e_curb) & (A < e_verge), h + 0.01, h)
    cls[(A >= e_verge) & (A < e_walk)] = CLS["sidewalk"]
    cls[A >= e_walk] = CLS["grass"]  # front yards / lots between buildings
    inst = np.zeros(g.shape, np.uint8)
    # lane paint (appearance only; still road): dashed centre line, solid parking-lane lines
    paint = (A < 0.06) & (np.mod(S, 6.0) < 3.0)
    paint |= np.abs(A - (road_half - 2.1)) < 0.05
    inst[paint & (cls == CLS["road"])] = 255
    s0, s1 = float(S.min()), float(S.max())
    for side in (1, -1):
        sel = left if side > 0 else ~left
        segs = _segments(rng, s0, s1, (8, 26), (3, 7), 0.3)
        hts = rng.uniform(6, 18, len(segs))
        setback = rng.uniform(0, 2.5, len(segs))
        ids = rng.integers(0, 4, len(segs))
        i, inside = _lookup(segs, S)
        wall0 = e_walk + setback[i]
        bld = sel & inside & (A >= wall0) & (A < wall0 + 14)
        h = np.where(bld, g + curb_h + hts[i], h)
        cls[bld] = CLS["building"]
        inst[bld] = ids[i][bld]
    world.height[:] = h
    world.cls[:] = cls
    world.inst[:] = inst
    world.start_objects()
    cyl, sph = [], []
    for side in (1, -1):
        k = 0 if side > 0 else 1
        vg, ch = float(vg2[k]), float(ch2[k])
        # parked cars along the parking lane, with gaps
        s = s0 + rng.uniform(0, 6)
        while s < s1:
            if rng.random() > 0.35:
                L, Wd = rng.uniform(3.9, 4.6), rng.uniform(1.7, 1.9)
                x, y = route.to_world(s, side * (road_half - 1.05 - rng.uniform(0, 0.15)))
                yaw = float(route.heading(s))
                prof = rounded_box(L, Wd, rng.uniform(0.82, 0.9), yaw, corner=0.35,
                                   cabin=(L * rng.uniform(0.45, 0.55), Wd - 0.25, rng.uniform(0.45, 0.6)))
                world.add_bump(float(x), float(y), L / 2 + 0.3, prof, CLS["car"], int(rng.integers(0, 4)))
            s += rng.uniform(5.2, 9.0)
        # lamp poles on the verge (or the sidewalk's kerb edge) and street trees between them
        d_pole = road_half + curb_w + (vg / 2 if vg > 0 else 0.4)
        s = s0 + rng.uniform(0, 10)
        while s < s1:
            x, y = route.to_world(s, side * d_pole)
            z0 = float(world.height_at(np.array([x]), np.array([y]))[0]) - 0.05
            top = z0 + rng.uniform(4.5, 6.5)
            cyl.append((float(x), float(y), rng.uniform(0.06, 0.1), z0, top, CLS["pole"], int(rng.integers(0, 4))))
            sph.append((float(x), float(y), top + 0.1, 0.22, CLS["pole"], 0))
            if vg >= 0.8 and rng.random() < 0.7:
                tx, ty = route.to_world(s + rng.uniform(5, 8), side * d_pole)
                add_tree(world, rng, float(tx), float(ty), scale=rng.uniform(0.8, 1.1))
            s += rng.uniform(14, 24)
        # a short sign post now and then, right at the curb
        for s in rng.uniform(s0, s1, 3):
            x, y = route.to_world(s, side * (road_half + curb_w + 0.25))
            z0 = float(world.height_at(np.array([x]), np.array([y]))[0]) - 0.05
            cyl.append((float(x), float(y), 0.04, z0, z0 + 2.4 + ch, CLS["pole"], 1))
    world.add_cylinders(cyl)
    world.add_spheres(sph)
