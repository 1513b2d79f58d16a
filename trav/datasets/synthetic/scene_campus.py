"""Campus: a paved main path through lawns, cross paths, a sidewalk along a building with
entrance steps, low curbs (4-8 cm) along parts of the path, flower beds, benches, lamp posts,
trees and hedges.

Paper cases: lawns and flower beds are flat and mostly flush with the path, so only
appearance says "do not drive here"; low curbs and steps are geometric obstacles in paving
colours; trees, hedges and benches occlude; cross paths and the sidewalk are traversable
ground the robot never drove on.
"""

from __future__ import annotations

import numpy as np

from trav.datasets.synthetic.drive import Route
from trav.datasets.synthetic.scene_parts import add_tree, patch_coords, scatter, terrain
from trav.datasets.synthetic.textures import CLS, fbm
from trav.datasets.synthetic.world import World, dome, rounded_box


def build(world: World, rng: np.random.Generator, route: Route, X, Y, S, D) -> None:
    """Fill ``world`` with a campus scene along ``route``."""
    off = rng.uniform(0, 100)
    A = np.abs(D)
    g = terrain(X, Y, [(0.35, 40.0), (0.006, 0.8)], off)
    world.ground[:] = g
    half = rng.uniform(1.4, 2.0)
    s_lo, s_hi = float(S.min()), float(S.max())
    side = 1.0 if rng.random() < 0.5 else -1.0
    Ds = D * side                                      # > 0 toward the building side
    walk0 = rng.uniform(6.5, 9.0)
    walk1 = walk0 + rng.uniform(2.2, 3.0)
    bld0 = walk1 + 1.2
    cls = np.full(g.shape, CLS["lawn"], np.uint8)
    h = g + 0.02                                       # lawn: 2 cm above the paving
    path = A < half
    # cross paths every 20-35 m, from the far lawn up to the sidewalk
    cross = np.zeros(g.shape, bool)
    s = s_lo + rng.uniform(5, 15)
    while s < s_hi:
        cross |= (np.abs(S - s) < rng.uniform(1.0, 1.5)) & (Ds < walk0 + 0.1)
        s += rng.uniform(20, 35)
    walk = (Ds >= walk0) & (Ds < walk1)
    paved = path | cross | walk
    cls[path | cross] = CLS["path"]
    cls[walk] = CLS["sidewalk"]
    h = np.where(paved, g, h)
    # low curbs along stretches of the main path's edges (elsewhere the lawn is flush)
    segs = np.cumsum(rng.uniform(6, 16, 64)) + s_lo - 10
    curbed = (np.searchsorted(segs, S) % 2 == 0) & ~cross
    curb_h = rng.uniform(0.04, 0.08)
    curb = curbed & (A >= half) & (A < half + 0.12)
    cls[curb] = CLS["curb"]
    h = np.where(curb, g + curb_h, h)
    # the building: walls behind the sidewalk, entrance steps up to doors
    inst = np.zeros(g.shape, np.uint8)
    bld = Ds >= bld0
    h = np.where(bld, g + rng.uniform(8, 14), h)
    cls[bld] = CLS["building"]
    inst[bld] = int(rng.integers(0, 4))
    s = s_lo + rng.uniform(3, 12)
    n_steps = int(rng.integers(3, 5))
    while s < s_hi:
        wdt = rng.uniform(3.5, 6.0)
        ent = (np.abs(S - s) < wdt / 2) & (Ds >= walk1) & (Ds < bld0 + 0.8)
        k = np.clip(np.floor((Ds - walk1) / (1.2 / n_steps)) + 1, 1, n_steps)
        h = np.where(ent, g + 0.15 * k, h)
        cls[ent] = CLS["steps"]
        s += rng.uniform(18, 30)
    world.height[:] = h
    world.cls[:] = cls
    world.inst[:] = inst
    world.start_objects()
    # flower beds: flat, flush patches beside the path and out on the lawns
    fs, fd = scatter(rng, route, int(rng.integers(10, 16)), (s_lo + 3, s_hi - 3),
                     [(-half - 4, -half - 0.2), (half + 0.2, half + 4), (-14, -5)],
                     clearance=1.4, min_gap=4)
    for s, d in zip(fs, fd, strict=True):
        if d * side > walk0 - 2.5:
            continue
        x, y = route.to_world(s, d)
        wwin = world.window(float(x), float(y), 2.5)
        if wwin is None:
            continue
        sl, Xw, Yw = wwin
        rx, ry = rng.uniform(0.8, 2.2), rng.uniform(0.5, 1.2)
        yaw = float(route.heading(s)) + rng.uniform(-0.3, 0.3)
        u, v = patch_coords(Xw, Yw, x, y, yaw, rx, ry)
        p = 4 if rng.random() < 0.5 else 2              # rounded rectangles and ellipses
        m = (np.abs(u) ** p + np.abs(v) ** p < 1) & (world.cls[sl] == CLS["lawn"])
        world.cls[sl][m] = CLS["flowerbed"]
    # benches facing the path, lamp posts along it
    for s in np.arange(s_lo + rng.uniform(4, 12), s_hi, 1.0)[:: int(rng.integers(12, 20))]:
        sd = 1.0 if rng.random() < 0.5 else -1.0
        x, y = route.to_world(s, sd * (half + 0.55))
        if not route.clear_of_robot(s, sd * (half + 0.55), 1.3):
            continue
        prof = rounded_box(1.7, 0.55, 0.48, float(route.heading(s)), corner=0.06)
        world.add_bump(float(x), float(y), 1.2, prof, CLS["bench"], int(rng.integers(0, 4)))
    cyl, sph = [], []
    for s in np.arange(s_lo + rng.uniform(2, 8), s_hi, rng.uniform(14, 20)):
        sd = 1.0 if rng.random() < 0.5 else -1.0
        x, y = route.to_world(s, sd * (half + 0.35))
        z0 = float(world.height_at(np.array([x]), np.array([y]))[0]) - 0.05
        top = z0 + rng.uniform(3.5, 4.5)
        cyl.append((float(x), float(y), 0.06, z0, top, CLS["pole"], 0))
        sph.append((float(x), float(y), top + 0.15, 0.25, CLS["pole"], 2))
    world.add_cylinders(cyl)
    world.add_spheres(sph)
    # hedges (bushes) in front of the building, trees out on the lawns
    for s in rng.uniform(s_lo, s_hi, int(rng.integers(8, 14))):
        x, y = route.to_world(s, side * (walk0 - rng.uniform(0.7, 1.5)))
        r = rng.uniform(0.5, 0.9)
        rough = lambda dx, dy, o=rng.uniform(0, 99): 0.3 * fbm(dx, dy, 0.5, octaves=2, offset=o)  # noqa: E731
        world.add_bump(float(x), float(y), 2.2 * r,
                       dome(2.0 * r, r, r * 1.1, yaw=float(route.heading(s)), power=0.35, rough=rough),
                       CLS["bush"], int(rng.integers(0, 4)))
    ts, td = scatter(rng, route, int(rng.integers(14, 22)), (s_lo, s_hi), [(-30, -half - 2), (half + 2, 30)],
                     clearance=2.5, min_gap=5)
    for s, d in zip(ts, td, strict=True):
        if walk0 - 2.0 < d * side:
            continue
        x, y = route.to_world(s, d)
        if world.inside(np.array([x]), np.array([y]))[0]:
            add_tree(world, rng, float(x), float(y), scale=rng.uniform(0.9, 1.4))
