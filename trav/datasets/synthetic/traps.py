"""Appearance traps of ``dataset=synthetic_hard`` (``docs/synthetic-world.md``): lighting
that differs between the train and test splits, and tall sparse grass that the LiDAR sees as
high but the robot drives through. Cast shadows are in ``shadows.py``; the camouflaged blocks
in ``scenes.add_camouflage``. Every trap is opt-in: off, none of this code runs and the world
is byte-identical to one built before the traps existed.
"""

from __future__ import annotations

import numpy as np

from trav.datasets.synthetic.drive import Route
from trav.datasets.synthetic.scene_parts import patch_coords, scatter
from trav.datasets.synthetic.textures import CLS, fbm
from trav.datasets.synthetic.world import World

#: ``dataset.lighting=shift``: the regime of each sequence. Train sequences are lit by a
#: midday-ish sun; the test sequences cycle through these, so the test split is a domain shift.
TRAIN_REGIME = "midday"
TEST_REGIMES = ("evening", "overcast")
REGIMES = (TRAIN_REGIME, *TEST_REGIMES)


def lighting_regime(lighting: str, i: int, num_sequences: int, test_sequences: int) -> str:
    """The lighting regime of sequence ``i``: ``default`` (the per-sequence random light of
    ``scenes.make_light``) unless ``lighting == "shift"``, where the train sequences get
    ``midday`` and test sequence ``j`` gets ``TEST_REGIMES[j % 2]`` (evening, overcast, ...)."""
    if lighting == "default":
        return "default"
    if lighting != "shift":
        raise ValueError(f"dataset.lighting={lighting!r} is not a lighting mode; valid: default, shift")
    n_train = num_sequences - test_sequences
    return TRAIN_REGIME if i < n_train else TEST_REGIMES[(i - n_train) % len(TEST_REGIMES)]


def shifted_light(rng: np.random.Generator, kind: str, regime: str) -> dict:
    """A sequence's lighting in one regime (the same keys as ``scenes.make_light``, plus the
    ambient term's shape ``ambient_floor + ambient_tilt * n_z``, default 0.55 + 0.25 n_z).

    - ``midday``: sun 35-65 deg up, clear to lightly hazy, exposure 0.95-1.1 (the train split);
    - ``evening``: sun 6-14 deg up and warm, long shadows; the camera's exposure opens up
      (1.25-1.45) because flat ground gets little direct light;
    - ``overcast``: the sun is a faint glow behind full cloud; a bright, almost uniform
      ambient dominates, so faces lose their shading (``ambient_tilt`` 0.03): a block that
      looks like the ground is marked by its geometry alone.
    """
    if regime not in REGIMES:
        raise ValueError(f"unknown lighting regime {regime!r}; valid: {', '.join(REGIMES)}")
    az = rng.uniform(0, 2 * np.pi)
    if regime == "midday":
        elev, warm, overcast, exposure = rng.uniform(35, 65), rng.uniform(0, 0.5), rng.uniform(0, 0.3), rng.uniform(0.95, 1.1)
    elif regime == "evening":
        elev, warm, overcast, exposure = rng.uniform(6, 14), 1.0, rng.uniform(0, 0.1), rng.uniform(1.25, 1.45)
    else:
        elev, warm, overcast, exposure = rng.uniform(30, 60), 0.0, 1.0, rng.uniform(0.9, 1.05)
    e = np.deg2rad(elev)
    sun_col = np.array([1.0, 0.96 - 0.16 * warm, 0.9 - 0.4 * warm])
    flat = regime == "overcast"
    return {
        "sun_dir": [float(np.cos(e) * np.cos(az)), float(np.cos(e) * np.sin(az)), float(np.sin(e))],
        "sun_col": sun_col.tolist(),
        "sun_int": float(0.06 if flat else (0.85 - 0.45 * overcast) * rng.uniform(0.9, 1.1)),
        "ambient": float(0.95 if flat else 0.5 + 0.35 * overcast - (0.1 if regime == "evening" else 0.0)),
        "ambient_col": [1.0, 1.0, 1.02] if flat else [0.92, 0.96, 1.05],
        "ambient_floor": 0.78 if flat else 0.55,
        "ambient_tilt": 0.03 if flat else 0.25,
        "sky_zenith": [0.62, 0.64, 0.67] if flat else [0.30 + 0.3 * overcast, 0.5 + 0.2 * overcast, 0.85 - 0.05 * overcast],
        "sky_horizon": [0.76, 0.77, 0.78] if flat else [0.78 + 0.1 * warm, 0.84 - 0.04 * warm, 0.9 - 0.15 * warm],
        "exposure": float(exposure),
        "haze_dist": float(rng.uniform(120, 220) if kind != "offroad" else rng.uniform(90, 160)),
        "cloud_seed": float(rng.uniform(0, 200)),
        "cloud_threshold": float(-2.0 if flat else rng.uniform(-0.1, 0.35) - 0.3 * overcast),
        "regime": regime,
    }


def add_tall_grass(world: World, rng: np.random.Generator, route: Route, S: np.ndarray, density: float,
                   ground: tuple[str, ...], reach: float = 6.0) -> int:
    """Patches of tall sparse grass (class ``tall_grass``) on the ``ground`` classes.

    ``density`` patches per 100 m of route, centred within ``reach`` metres of the centreline,
    the driven path included (the robot drives through grass, as on RELLIS-3D), each an
    ellipse of 1.5-4 m by 1-2.5 m radii with a noisy edge. Only ground-class cells change, and
    only their class: the surface stays where it was, so the camera sees a flat patch of a
    different look, while the LiDAR's blade returns (``sensors.render_lidar``) stand 0.2-0.5 m
    above it, the way a geometric labeler sees a step. A simplification: the camera sees no
    blades standing up. Returns the number of patches drawn."""
    ground_ids = np.array([CLS[n] for n in ground])
    s0, s1 = float(S.min()) + 3, float(S.max()) - 3
    n = int(round(density * (s1 - s0) / 100.0))
    if n <= 0:
        return 0
    cs, cd = scatter(rng, route, n, (s0, s1), [(-reach, reach)], clearance=-10.0, min_gap=3.0)
    placed = 0
    for s, d in zip(cs, cd, strict=True):
        x, y = (float(v) for v in route.to_world(s, d))
        rx, ry = rng.uniform(1.5, 4.0), rng.uniform(1.0, 2.5)
        w = world.window(x, y, rx + 0.5)
        if w is None:
            continue
        sl, Xw, Yw = w
        yaw = float(route.heading(s)) + rng.uniform(-0.6, 0.6)
        u, v = patch_coords(Xw, Yw, x, y, yaw, rx, ry)
        rough = 0.35 * fbm(Xw, Yw, 1.2, octaves=2, offset=float(rng.uniform(0, 99)))
        m = ((u * u + v * v) * (1 + rough) < 1) & np.isin(world.cls[sl], ground_ids)
        if not m.any():
            continue
        world.cls[sl][m] = CLS["tall_grass"]
        world.inst[sl][m] = rng.integers(0, 4)
        placed += 1
    return placed
