"""Scene construction shared by the three kinds (``urban``, ``offroad``, ``campus``): the
world raster around a route, per-sequence lighting, object scattering away from the robot's
path, trees. The kinds themselves live in ``scene_urban.py``, ``scene_offroad.py`` and
``scene_campus.py``; :func:`build_world` dispatches.
"""

from __future__ import annotations

import numpy as np

from trav.datasets.synthetic.drive import Route, make_route
from trav.datasets.synthetic.textures import CLS, INST_BARK, camo_inst, fbm
from trav.datasets.synthetic.world import World, rounded_box

KINDS = ("urban", "offroad", "campus")

#: Half-width (m) of the robot's swept corridor kept free of anything non-traversable.
ROBOT_HALF_WIDTH = 0.55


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


def scatter(rng: np.random.Generator, route: Route, n: int, s_range: tuple[float, float],
            d_ranges: list[tuple[float, float]], clearance: float,
            min_gap: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random route positions (s, d) with ``d`` drawn from the union of ``d_ranges``,
    rejecting those within ``clearance`` (+ robot half width) of the robot's path and closer
    than ``min_gap`` to an earlier one. Returns (s (k,), d (k,)) with k <= n."""
    m = 4 * n
    s = rng.uniform(*s_range, m)
    which = rng.integers(0, len(d_ranges), m)
    lo = np.array([r[0] for r in d_ranges])[which]
    hi = np.array([r[1] for r in d_ranges])[which]
    d = rng.uniform(lo, hi)
    ok = route.clear_of_robot(s, d, ROBOT_HALF_WIDTH + clearance)
    s, d = s[ok], d[ok]
    if min_gap > 0 and len(s):
        keep: list[int] = []
        for i in range(len(s)):  # small n (objects, not pixels)
            if all(np.hypot(s[i] - s[j], d[i] - d[j]) >= min_gap for j in keep):
                keep.append(i)
            if len(keep) == n:
                break
        return s[keep], d[keep]
    return s[:n], d[:n]


def patch_coords(Xw: np.ndarray, Yw: np.ndarray, x: float, y: float, yaw: float, rx: float,
                 ry: float) -> tuple[np.ndarray, np.ndarray]:
    """World cell centres ``(Xw, Yw)`` (metres) in the frame of a patch centred at ``(x, y)``,
    turned by ``yaw`` (rad) and scaled by its half-axes ``(rx, ry)``: ``u**2 + v**2 < 1`` is
    the ellipse, ``|u|**p + |v|**p < 1`` a rounded rectangle. Same shapes as ``Xw``."""
    c, sn = np.cos(yaw), np.sin(yaw)
    return (c * (Xw - x) + sn * (Yw - y)) / rx, (-sn * (Xw - x) + c * (Yw - y)) / ry


def add_tree(world: World, rng: np.random.Generator, x: float, y: float, scale: float = 1.0,
             broadleaf: bool = True) -> None:
    """A tree: a trunk cylinder and a crown of 2-4 overlapping spheres (class ``tree``)."""
    z0 = float(world.height_at(np.array([x]), np.array([y]))[0]) - 0.1
    trunk_r = rng.uniform(0.12, 0.25) * scale
    crown_z = z0 + rng.uniform(2.2, 3.5) * scale
    inst = int(rng.integers(0, 4))
    world.add_cylinders([(x, y, trunk_r, z0, crown_z + 0.5, CLS["tree"], INST_BARK)])
    n = int(rng.integers(2, 5)) if broadleaf else 1
    rows = []
    for _ in range(n):
        r = rng.uniform(1.0, 1.9) * scale
        off = rng.normal(0, 0.55 * scale, 2) if n > 1 else np.zeros(2)
        rows.append((x + off[0], y + off[1], crown_z + r * rng.uniform(0.5, 0.9), r, CLS["tree"], inst))
    world.add_spheres(rows)


def add_camouflage(world: World, rng: np.random.Generator, route: Route, S: np.ndarray, density: float,
                   ground: tuple[str, ...], reach: float = 7.0, margin: float = 0.3) -> int:
    """Low blocky obstacles that look exactly like the ground around them (``camo_rock``).

    ``density`` per 100 m of route, at lateral offsets within ``reach`` metres of the
    centreline (on the drivable surface and beside it) but keeping ``ROBOT_HALF_WIDTH`` +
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


def fbm_grid(X: np.ndarray, Y: np.ndarray, scale: float, octaves: int = 3, offset: float = 0.0) -> np.ndarray:
    """:func:`fbm` over a whole world grid (R, C), evaluated on a coarser grid that still
    resolves its finest octave and upsampled bilinearly (big worlds build fast)."""
    cell = float(X[0, 1] - X[0, 0])
    step = max(int(scale / (3 * 2 ** (octaves - 1)) / cell), 1)
    if step == 1:
        return fbm(X, Y, scale, octaves=octaves, offset=offset)
    # include the last row/column so the upsampled grid spans the same extent
    rs = np.r_[0 : X.shape[0] : step, X.shape[0] - 1]
    cs = np.r_[0 : X.shape[1] : step, X.shape[1] - 1]
    coarse = fbm(X[np.ix_(rs, cs)], Y[np.ix_(rs, cs)], scale, octaves=octaves, offset=offset)
    # separable linear interpolation in float32 (cv2.remap would quantise the fractions)
    def weights(n, knots):
        f = np.interp(np.arange(n), knots, np.arange(len(knots)))
        i0 = np.minimum(f.astype(np.int64), len(knots) - 2)
        return i0, (f - i0).astype(np.float32)

    c0, wc = weights(X.shape[1], cs)
    r0, wr = weights(X.shape[0], rs)
    tmp = coarse[:, c0] * (1 - wc) + coarse[:, c0 + 1] * wc
    return tmp[r0] * (1 - wr)[:, None] + tmp[r0 + 1] * wr[:, None]


def terrain(X: np.ndarray, Y: np.ndarray, amps: list[tuple[float, float]], offset: float) -> np.ndarray:
    """Sum of fBm layers ``[(amplitude m, feature scale m), ...]`` at world (X, Y): (R, C) float32."""
    out = np.zeros(X.shape, np.float32)
    for k, (a, sc) in enumerate(amps):
        out += a * fbm_grid(X, Y, sc, octaves=3, offset=offset + 13 * k)
    return out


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
    from trav.datasets.synthetic import scene_campus, scene_offroad, scene_urban, traps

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
