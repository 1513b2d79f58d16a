"""Bird's-eye-view traversability ground truth of the synthetic world, for scoring maps.

The world knows what is where everywhere (:class:`~trav.datasets.synthetic.world.World`), so
the GT of a world-aligned grid cell is read from the scene itself rather than from any
sensor: the class of the top surface (heightfield class raster at the cell centre), with the
vertical primitives on top of it (pole and trunk cylinders cover their disc), and tree crowns
(spheres) only where they hang lower than ``clearance`` above the ground (a robot drives
under a high crown, not through a low one). Classes map to 1 / 0 / 255 through the
dataset's :class:`~trav.datasets.classes.ClassMap`, exactly as the camera GT does; cells
outside the world are 255.
"""

from __future__ import annotations

import numpy as np

from trav.datasets.classes import ClassMap
from trav.datasets.synthetic.world import World


def bev_ground_truth(world: World, class_map: ClassMap, origin: tuple[float, float], resolution: float,
                     shape: tuple[int, int], clearance: float = 1.5) -> np.ndarray:
    """GT of a world-aligned grid.

    Args:
        world: the sequence's world (``trav.datasets.synthetic.generate.sequence_world``).
        class_map: class id -> 1 traversable / 0 not / 255 ignore.
        origin: world ``(x, y)`` of the lower-left corner of cell (0, 0) (metres).
        resolution: cell side (m). shape: ``(rows, cols)``; row i at world
            ``y = origin_y + (i + 0.5) * resolution``, column j at ``x = origin_x + (j + 0.5) * resolution``
            (:class:`trav.deploy.mapping.TraversabilityMap`'s layout).
        clearance: crowns whose underside is higher than this above the ground are ignored (m).
    Returns:
        (rows, cols) uint8: 1 traversable, 0 not, 255 unknown / ignore.
    """
    R, C = (int(v) for v in shape)
    xs = origin[0] + (np.arange(C) + 0.5) * resolution
    ys = origin[1] + (np.arange(R) + 0.5) * resolution
    X, Y = np.meshgrid(xs, ys)
    cls = world.nearest(world.cls, X, Y).astype(np.int64)
    for cx, cy, r, _z0, _z1, c, _inst in world.cylinders:
        cls[(X - cx) ** 2 + (Y - cy) ** 2 <= r * r] = int(c)
    if len(world.spheres):
        ground = world.sample(world.ground, X, Y)
        for cx, cy, cz, r, c, _inst in world.spheres:
            d2 = (X - cx) ** 2 + (Y - cy) ** 2
            inside = d2 <= r * r
            if not inside.any():
                continue
            underside = cz - np.sqrt(np.maximum(r * r - d2, 0.0))
            cls[inside & (underside - ground < clearance)] = int(c)
    gt = class_map(cls)
    gt[~world.inside(X, Y)] = 255
    return gt


def synthetic_bev_gt(dataset, sequence: str, origin: tuple[float, float], resolution: float,
                     shape: tuple[int, int], clearance: float = 1.5) -> np.ndarray:
    """:func:`bev_ground_truth` for a sequence of a :class:`~trav.datasets.synthetic.SyntheticDataset`
    (the world is rebuilt from the dataset's parameters: deterministic, a few seconds)."""
    from trav.datasets.synthetic.generate import sequence_world

    p = dataset.params
    if sequence not in p.sequence_names:
        raise KeyError(f"{sequence!r} is not a sequence of this synthetic world ({', '.join(p.sequence_names)})")
    world, *_ = sequence_world(p, p.sequence_names.index(sequence))
    return bev_ground_truth(world, p.class_map(), origin, resolution, shape, clearance)
