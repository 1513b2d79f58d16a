"""The synthetic world's ontology and appearance: class ids, per-class colour palettes,
procedural value-noise textures (sampled at world coordinates, so a surface looks the same
from every frame), LiDAR reflectivity, and the sky.

All colours are linear-ish RGB floats in [0, 1]; the camera converts to uint8 at the end.
"""

from __future__ import annotations

import numpy as np

#: The shared ontology of every scene kind (ids are stable: they are written to disk).
CLASS_NAMES: dict[int, str] = {
    0: "void", 1: "sky", 2: "road", 3: "sidewalk", 4: "curb", 5: "dirt", 6: "grass",
    7: "lawn", 8: "flowerbed", 9: "mud", 10: "puddle", 11: "bush", 12: "tree", 13: "rock",
    14: "log", 15: "car", 16: "pole", 17: "building", 18: "bench", 19: "steps", 20: "path",
    21: "camo_rock", 22: "tall_grass",
}
CLS = {name: cid for cid, name in CLASS_NAMES.items()}
NUM_CLASSES = len(CLASS_NAMES)

#: Classes only an opt-in option places (``dataset.camouflage``, ``dataset.tall_grass``); a
#: world without them writes the ontology without them, so default worlds stay byte-identical
#: to earlier versions.
OPTIONAL_CLASSES = ("camo_rock", "tall_grass")

#: Classes that stand up from the ground (the "obstacles" of the tests and docs).
OBSTACLE_CLASSES = ("curb", "bush", "tree", "rock", "log", "car", "pole", "building", "bench", "steps",
                    "camo_rock")


def ontology(optional: bool | tuple[str, ...] = False) -> dict[int, str]:
    """class id -> name written to a world's ``classes.yaml``: without :data:`OPTIONAL_CLASSES`,
    except all of them for ``optional=True`` or the named ones for a tuple of names."""
    keep = set(OPTIONAL_CLASSES) if optional is True else set(optional or ())
    return {i: n for i, n in CLASS_NAMES.items() if n not in OPTIONAL_CLASSES or n in keep}


def _rgb(*hexes: str) -> list[tuple[float, float, float]]:
    return [tuple(int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4)) for h in hexes]


# name: (palette of 4 colours picked by instance, texture amplitude, texture scale in m,
#        LiDAR reflectivity). Bush is deliberately close to grass: only geometry tells them
# apart (the paper's "bushes whose appearance resembles grass"); lawn is flat like a path
# and only its colour says "do not drive here".
_APPEARANCE = {
    "void": (_rgb("808080", "808080", "808080", "808080"), 0.0, 1.0, 0.0),
    "sky": (_rgb("9cc0e6", "9cc0e6", "9cc0e6", "9cc0e6"), 0.0, 1.0, 0.0),
    "road": (_rgb("4a4b4f", "525357", "47484c", "56575a"), 0.10, 0.6, 0.12),
    "sidewalk": (_rgb("a6a39c", "9d9a94", "aeaaa2", "a19e99"), 0.10, 0.8, 0.35),
    "curb": (_rgb("b4b0a8", "aba79f", "bab6ad", "b0aca4"), 0.08, 0.5, 0.40),
    "dirt": (_rgb("857462", "8b7a66", "7e6d5b", "8a7762"), 0.28, 0.7, 0.30),
    "grass": (_rgb("6c8740", "7d8f48", "5f7d3a", "82904e"), 0.34, 0.35, 0.45),
    "lawn": (_rgb("4f9a3a", "4b9537", "53a03d", "4d9839"), 0.14, 0.25, 0.50),
    "flowerbed": (_rgb("5a3f2c", "5e432e", "553b29", "61462f"), 0.20, 0.4, 0.30),
    "mud": (_rgb("5a4632", "554230", "5f4a35", "523f2d"), 0.18, 0.9, 0.20),
    "puddle": (_rgb("4a5660", "46525c", "4e5a63", "48545e"), 0.05, 2.0, 0.03),
    "bush": (_rgb("627f3c", "6b8642", "5a7838", "718a46"), 0.36, 0.3, 0.50),
    "tree": (_rgb("3f5f2a", "4f6a30", "3a5826", "56703a"), 0.45, 0.5, 0.45),
    "rock": (_rgb("8a8680", "7f7b76", "948f87", "85817a"), 0.20, 0.3, 0.40),
    "log": (_rgb("6b5037", "735739", "634a33", "6f5338"), 0.25, 0.2, 0.35),
    "car": (_rgb("a3262a", "24457a", "c9c9c4", "2d2f33"), 0.04, 1.5, 0.70),
    "pole": (_rgb("6c7074", "5f6366", "74787c", "686c70"), 0.05, 0.5, 0.60),
    "building": (_rgb("b9a48a", "a9aeb2", "c2b59d", "9a8478"), 0.08, 1.2, 0.45),
    "bench": (_rgb("7a5436", "6e4c31", "815a3a", "5b5f63"), 0.12, 0.2, 0.40),
    "steps": (_rgb("bdb8ae", "b5b0a6", "c3bdb3", "b8b3a9"), 0.08, 0.6, 0.40),
    "path": (_rgb("b8a890", "b2a28a", "bdae96", "b4a48c"), 0.10, 0.5, 0.38),
    # camouflaged obstacle: never drawn with these (it takes the ground's look, see
    # appearance_class); the entry only keeps the tables dense
    "camo_rock": (_rgb("857462", "8b7a66", "7e6d5b", "8a7762"), 0.28, 0.7, 0.30),
    # tall sparse grass (dataset.tall_grass): straw-green, coarser and brighter than grass;
    # drawn flat for the camera, its blades are LiDAR returns 0.2-0.5 m up (sensors.py)
    "tall_grass": (_rgb("9a9a52", "a3a058", "8f9450", "aaa766"), 0.42, 0.18, 0.45),
}

PALETTE = np.array([_APPEARANCE[CLASS_NAMES[i]][0] for i in range(NUM_CLASSES)], np.float32)
TEX_AMP = np.array([_APPEARANCE[CLASS_NAMES[i]][1] for i in range(NUM_CLASSES)], np.float32)
TEX_SCALE = np.array([_APPEARANCE[CLASS_NAMES[i]][2] for i in range(NUM_CLASSES)], np.float32)
REFLECTIVITY = np.array([_APPEARANCE[CLASS_NAMES[i]][3] for i in range(NUM_CLASSES)], np.float32)

_LATTICE = np.random.default_rng(12345).random((256, 256)).astype(np.float32)
_FLAT = _LATTICE.ravel()


def value_noise(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Smooth value noise in [0, 1] at lattice coordinates ``(x, y)`` (any shape, float).

    A fixed 256x256 random lattice (period 256 units), smoothstep-interpolated; the same
    coordinates always give the same value, which keeps textures stable across frames."""
    xf, yf = np.floor(x), np.floor(y)
    fx, fy = (x - xf).astype(np.float32), (y - yf).astype(np.float32)
    xi, yi = xf.astype(np.int32) & 255, yf.astype(np.int32) & 255
    x1, y1 = (xi + 1) & 255, (yi + 1) & 255
    sx, sy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    r0, r1 = yi << 8, y1 << 8
    v00, v01 = np.take(_FLAT, r0 | xi), np.take(_FLAT, r0 | x1)
    v10, v11 = np.take(_FLAT, r1 | xi), np.take(_FLAT, r1 | x1)
    a = v00 + (v01 - v00) * sx
    b = v10 + (v11 - v10) * sx
    return a + (b - a) * sy


def fbm(x: np.ndarray, y: np.ndarray, scale: float | np.ndarray, octaves: int = 4,
        offset: float = 0.0) -> np.ndarray:
    """Fractal (multi-octave) value noise in about [-1, 1] at world coordinates (metres).

    ``scale`` is the size (m) of the coarsest octave's features; ``offset`` decorrelates
    different uses of the same lattice."""
    out = np.zeros(np.shape(x), np.float32)
    amp, norm = 1.0, 0.0
    inv = 1.0 / np.asarray(scale, np.float64)
    for k in range(octaves):
        f = inv * (2.0**k)
        out += amp * value_noise(x * f + offset + 17.3 * k, y * f - offset + 31.7 * k)
        norm += amp
        amp *= 0.5
    return (out / norm - 0.5) * 2.0


INST_PAINT, INST_BARK = 255, 254  # special appearance indices (road paint, tree bark)


def camo_inst(ground_cls: np.ndarray, ground_inst: np.ndarray) -> np.ndarray:
    """Appearance index of a ``camo_rock`` cell that looks like ground ``(class, inst)``:
    ``4 * class + inst % 4`` (< 254 for every class id, so it never reads as paint or bark)."""
    return (4 * np.asarray(ground_cls, np.int64) + (np.asarray(ground_inst, np.int64) & 3)).astype(np.uint8)


def appearance_class(cls: np.ndarray, inst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) class ids and appearance indices -> the (class, inst) whose look (palette, texture,
    LiDAR reflectivity) a hit takes: itself, except ``camo_rock``, which takes the ground's
    encoded by :func:`camo_inst`. Returns two (N,) int64."""
    cls = np.asarray(cls, np.int64)
    inst = np.asarray(inst, np.int64)
    camo = cls == CLS["camo_rock"]
    if not camo.any():
        return cls, inst
    return np.where(camo, inst >> 2, cls), np.where(camo, inst & 3, inst)


def surface_albedo(cls: np.ndarray, inst: np.ndarray, p: np.ndarray, normal: np.ndarray,
                   hag: np.ndarray) -> np.ndarray:
    """Per-hit base colour before lighting.

    Args:
        cls: (N,) int class ids. inst: (N,) int instance appearance index (0..3 pick the
            class palette; ``INST_PAINT`` road paint, ``INST_BARK`` a tree trunk; a
            ``camo_rock`` takes the ground's look, see :func:`appearance_class`).
        p: (N, 3) world hit points. normal: (N, 3) unit world normals.
        hag: (N,) height of the hit above the floor beneath it (m): cars get dark tyres
            below and glass above their body line.
    Returns:
        (N, 3) float32 RGB albedo in [0, 1].
    """
    cls, inst = appearance_class(cls, inst)
    steep = np.abs(normal[:, 2]) < 0.5
    # texture coordinates: world xy on flat ground, (along-wall, z) on steep faces
    # a fixed mix rather than the (raster-noisy) face direction keeps facades continuous
    along = p[:, 0] + 0.35 * p[:, 1]
    u = np.where(steep, along, p[:, 0])
    v = np.where(steep, p[:, 2], p[:, 1])
    base = PALETTE[cls, inst & 3]
    n1 = fbm(u, v, TEX_SCALE[cls], octaves=4)
    n2 = fbm(u, v, TEX_SCALE[cls] * 0.15, octaves=2, offset=91.0)  # fine grain
    col = base * (1.0 + (TEX_AMP[cls] * (0.7 * n1 + 0.5 * n2))[:, None])
    # flower beds: soil with scattered blossoms (red, yellow, violet) from a fine noise
    fb = cls == CLS["flowerbed"]
    if fb.any():
        blossom = fbm(u[fb], v[fb], 0.12, octaves=2, offset=7.0)
        hue = (value_noise(u[fb] * 1.3, v[fb] * 1.3) * 3).astype(np.int64) % 3
        flowers = np.array([[0.78, 0.16, 0.2], [0.9, 0.78, 0.2], [0.55, 0.3, 0.7]], np.float32)[hue]
        leaf = np.array([0.25, 0.42, 0.18], np.float32)
        c = np.where((blossom > 0.12)[:, None], flowers, np.where((blossom > -0.15)[:, None], leaf, col[fb]))
        col[fb] = c
    # building facades: a grid of darker windows
    bd = (cls == CLS["building"]) & steep
    if bd.any():
        wu, wz = np.mod(along[bd], 3.0), np.mod(p[bd, 2] - 0.4, 3.2)
        win = (wu > 0.9) & (wu < 2.2) & (wz > 1.0) & (wz < 2.4)
        col[bd] = np.where(win[:, None], np.array([0.2, 0.26, 0.32], np.float32), col[bd])
    car = cls == CLS["car"]
    if car.any():
        dark = np.array([0.08, 0.08, 0.09], np.float32)
        glass = np.array([0.16, 0.2, 0.25], np.float32)
        col[car] = np.where((hag[car] < 0.3)[:, None], dark, np.where((hag[car] > 0.9)[:, None], glass, col[car]))
    bark = inst == INST_BARK
    col[bark] = np.array([0.33, 0.25, 0.18], np.float32) * (1 + 0.25 * n1[bark, None])
    paint = inst == INST_PAINT
    col[paint] = np.array([0.86, 0.86, 0.82], np.float32) * (1 + 0.05 * n1[paint, None])
    return np.clip(col, 0.0, 1.0)


def sky_colour(d: np.ndarray, light: dict) -> np.ndarray:
    """(N, 3) unit world ray directions -> (N, 3) float32 sky RGB (gradient, sun glow, clouds)."""
    elev = np.clip(d[:, 2], 0.0, 1.0)
    zen = np.asarray(light["sky_zenith"], np.float32)
    hor = np.asarray(light["sky_horizon"], np.float32)
    t = (1.0 - np.exp(-elev * 4.0))[:, None]
    col = hor * (1 - t) + zen * t
    sun = np.asarray(light["sun_dir"], np.float64)
    glow = np.clip(d @ sun, 0.0, 1.0) ** 64
    col = col + 0.5 * glow[:, None].astype(np.float32)
    # clouds: noise on the direction projected onto a high plane
    k = 1.0 / np.maximum(d[:, 2], 0.05)
    cl = fbm(d[:, 0] * k * 300.0, d[:, 1] * k * 300.0, 400.0, octaves=4, offset=light["cloud_seed"])
    # fade clouds out toward the horizon, where the plane projection stretches them
    fade = np.clip((elev - 0.04) / 0.12, 0.0, 1.0)[:, None]
    cover = np.clip((cl - light["cloud_threshold"]) * 3.0, 0.0, 1.0)[:, None] * fade
    col = col * (1 - cover) + np.float32(0.92) * cover
    return np.clip(col, 0.0, 1.0).astype(np.float32)
