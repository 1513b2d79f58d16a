"""Scene parts shared by the three kinds and the traps: object scattering away from the
robot's path, patch coordinates, trees, fractal terrain. ``scenes.py`` builds a world with them
and dispatches to ``scene_urban.py``, ``scene_offroad.py``, ``scene_campus.py``; those and
``traps.py`` import from here, so the imports run one way (scenes -> kinds -> parts).
"""

from __future__ import annotations

import numpy as np

from trav.datasets.synthetic.drive import Route
from trav.datasets.synthetic.textures import CLS, INST_BARK, fbm
from trav.datasets.synthetic.world import World

#: Half-width (m) of the robot's swept corridor kept free of anything non-traversable.
ROBOT_HALF_WIDTH = 0.55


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
