"""Scene construction shared by the three kinds (``urban``, ``offroad``, ``campus``): the
world raster around a route, per-sequence lighting, camouflaged blocks. The kinds themselves
live in ``scene_urban.py``, ``scene_offroad.py`` and ``scene_campus.py`` (their shared parts,
scattering, trees, terrain, in ``scene_parts.py``); :func:`build_world` dispatches.
"""

from __future__ import annotations

import numpy as np

from trav.datasets.synthetic import scene_campus, scene_offroad, scene_urban, traps
from trav.datasets.synthetic.drive import Route, make_route
from trav.datasets.synthetic.scene_parts import scatter
from trav.datasets.synthetic.textures import CLS, camo_inst
from trav.datasets.synthetic.world import World, rounded_box

KINDS = ("urban", "offroad", "campus")



def make_light(rng: np.random.Generator, kind: str) -> dict:
    """Per-sequence lighting: sun direction/intensity, colour temperature, sky, haze."""
    elev = np.deg2rad(rng.uniform(25, 65))
    az = rng.uniform(0, 2 * np.pi)
    warm = rng.uniform(0, 1)  # 0 neutral midday, 1 warm afternoon light
    overcast = rng.uniform(0, 0.6)
    sun_col = np.array([1.0, 0.96 - 0.08 * warm, 0.9 - 0.2 * warm])
    return {
        "sun_dir": [float(np.cos(elev) * np.cos(az)), float(np.cos(elev) * np.sin(az)), float(np.sin(elev))],
        "sun_col": sun_col.tolist(),
        "sun_int": float((0.85 - 0.45 * overcast) * rng.uniform(0.9, 1.1)),
        "ambient": float(0.5 + 0.35 * overcast),
        "ambient_col": [0.92, 0.96, 1.05],
        "sky_zenith": [0.30 + 0.3 * overcast, 0.5 + 0.2 * overcast, 0.85 - 0.05 * overcast],
        "sky_horizon": [0.78 + 0.05 * warm, 0.84, 0.9 - 0.05 * warm],
        "exposure": float(rng.uniform(0.95, 1.1)),
        "haze_dist": float(rng.uniform(120, 220) if kind != "offroad" else rng.uniform(90, 160)),
        "cloud_seed": float(rng.uniform(0, 200)),
        "cloud_threshold": float(rng.uniform(-0.1, 0.35) - 0.3 * overcast),
    }


def new_world(kind: str, route: Route, x_range: tuple[float, float], half_width: float,
              cell: float) -> tuple[World, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """An empty world covering the route's x range and ``half_width`` metres either side.

    Returns ``(world, X, Y, S, D)``: the world plus (R, C) float32 grids of cell-centre world
    coordinates and route coordinates."""
    y_lo = float(route.yc.min()) - half_width
    y_hi = float(route.yc.max()) + half_width
    C = int((x_range[1] - x_range[0]) / cell) + 1
    R = int((y_hi - y_lo) / cell) + 1
    z = np.zeros((R, C), np.float32)
    w = World(kind, float(x_range[0]), y_lo, cell, z, z.copy(), np.zeros((R, C), np.uint8),
              np.zeros((R, C), np.uint8))
    X, Y = w.grid()
    S, D = route.lateral(X, Y)
    return w, X, Y, S, D


def add_camouflage(world: World, rng: np.random.Generator, route: Route, S: np.ndarray, density: float,
                   ground: tuple[str, ...], reach: float = 7.0, margin: float = 0.3) -> int:
    """Low blocky obstacles that look exactly like the ground around them (``camo_rock``).

    ``density`` per 100 m of route, at lateral offsets within ``reach`` metres of the
    centreline (on the drivable surface and beside it) but keeping ``scene_parts.ROBOT_HALF_WIDTH`` +
    the block's half diagonal + ``margin`` clear of the robot's path, so the driven footprint
    stays traversable. Each block (0.4-1.4 m x 0.4-0.9 m, 0.3-0.8 m high, rounded corners)
    stands on a cell of a ``ground`` class and every one of its cells takes the appearance
    (palette, texture, reflectivity; :func:`~trav.datasets.synthetic.textures.camo_inst`)
    of the ground cell beneath it (or of its centre's, where that cell is no ground class):
    only geometry and shading tell it apart. Drawn last, over everything. Returns the count.
    """
    ground_ids = np.array([CLS[n] for n in ground])
    s0, s1 = float(S.min()) + 3, float(S.max()) - 3
    n = int(round(density * (s1 - s0) / 100.0))
    if n <= 0:
        return 0
    L, Wd = rng.uniform(0.4, 1.4, n), rng.uniform(0.4, 0.9, n)
    hgt, yaw = rng.uniform(0.3, 0.8, n), rng.uniform(0, np.pi, n)
    half = 0.5 * np.hypot(1.4, 0.9)  # the largest block's half diagonal
    cs, cd = scatter(rng, route, n, (s0, s1), [(-reach, reach)], clearance=half + margin, min_gap=1.2)
    placed = 0
    for k, (s, d) in enumerate(zip(cs, cd, strict=True)):
        x, y = (float(v) for v in route.to_world(s, d))
        w = world.window(x, y, half + world.cell)
        c0 = int(world.nearest(world.cls, np.array([x]), np.array([y]))[0])
        if w is None or c0 not in ground_ids:
            continue
        sl, Xw, Yw = w
        i0 = int(world.nearest(world.inst, np.array([x]), np.array([y]))[0])
        h, m = rounded_box(L[k], Wd[k], hgt[k], yaw[k], corner=0.08)(Xw - x, Yw - y)
        top = (world.floor if world.floor is not None else world.ground)[sl] + h
        win = m & (top > world.height[sl])
        under, under_inst = world.cls[sl], world.inst[sl]
        is_ground = np.isin(under, ground_ids)
        app = camo_inst(np.where(is_ground, under, c0), np.where(is_ground, under_inst, i0))
        world.height[sl][win] = top[win]
        world.inst[sl][win] = app[win]
        world.cls[sl][win] = CLS["camo_rock"]
        placed += 1
    return placed


def build_world(kind: str, rng: np.random.Generator, *, drive_length: float, cell: float = 0.05,
                behind: float = 25.0, ahead: float = 65.0, half_width: float = 40.0,
                camouflage: float = 0.0, ground: tuple[str, ...] = (), tall_grass: float = 0.0,
                light_regime: str = "default") -> World:
    """Build one sequence's world of ``kind`` around a fresh random route.

    ``drive_length`` (m) is how far the robot drives; the world extends ``behind`` metres before
    the start and ``ahead`` beyond the end (the camera's range) and ``half_width`` sideways.
    ``camouflage`` > 0 adds that many ground-looking obstacles per 100 m of route on the
    ``ground`` classes (:func:`add_camouflage`; drawn after the kind's scene, so at 0 the rng
    stream and the world are unchanged). ``tall_grass`` > 0 adds that many patches of tall grass
    per 100 m (``traps.add_tall_grass``, after the camouflage); ``light_regime`` other than
    ``default`` lights the sequence with ``traps.shifted_light``. ``world.meta['route']`` holds
    the :class:`Route`."""

    builders = {"urban": scene_urban.build, "offroad": scene_offroad.build, "campus": scene_campus.build}
    if kind not in builders:
        raise ValueError(f"unknown synthetic scene kind {kind!r}; valid: {', '.join(KINDS)}")
    x_range = (-behind, drive_length + ahead)
    params = {"urban": dict(amplitude=2.0, offset_range=(-1.1, 1.1)),
              "offroad": dict(amplitude=3.5, offset_range=(-0.5, 0.5), wavelength=(30.0, 70.0)),
              "campus": dict(amplitude=2.5, offset_range=(-0.45, 0.45))}[kind]
    route = make_route(rng, x_range[0] - 5, x_range[1] + 5, **params)
    world, X, Y, S, D = new_world(kind, route, x_range, half_width, cell)
    world.meta["route"] = route
    world.light = make_light(rng, kind) if light_regime == "default" else traps.shifted_light(rng, kind, light_regime)
    builders[kind](world, rng, route, X, Y, S, D)
    if camouflage > 0:
        world.meta["camouflage"] = add_camouflage(world, rng, route, S, camouflage, ground)
    if tall_grass > 0:
        world.meta["tall_grass"] = traps.add_tall_grass(world, rng, route, S, tall_grass, ground)
    world.finalize()
    return world
