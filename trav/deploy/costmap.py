"""The map as a ROS map_server occupancy map (``costmap.pgm`` + ``costmap.yaml``), loadable by
ROS 2 Nav2's ``map_server`` (and ROS 1's) unchanged.

Format (the map_server's documented YAML keys): ``image``, ``mode``, ``resolution`` (m/cell),
``origin`` ``[x, y, yaw]`` of the lower-left pixel's corner in the map frame, ``negate``,
``occupied_thresh``, ``free_thresh``. With ``negate: 0`` a pixel value ``p`` reads as the
occupancy ``(255 - p) / 255``; ``mode: trinary`` makes it occupied above ``occupied_thresh``,
free below ``free_thresh`` and unknown between. We write three values only:

* free (traversability >= threshold): 254, occupancy 0.004;
* occupied (traversability < threshold): 0, occupancy 1.0;
* unknown (no value in the layer): 205, occupancy 0.196 -- between the ROS defaults
  ``free_thresh: 0.196`` and ``occupied_thresh: 0.65`` (205 is what map_saver writes for
  unknown, and it reads back as unknown with these thresholds).

The graded traversability is in ``layers.npz``; a trinary image cannot hold it without some
grey levels reading as unknown.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FREE, OCCUPIED, UNKNOWN = 254, 0, 205
OCCUPIED_THRESH, FREE_THRESH = 0.65, 0.196  # the ROS map_server defaults


def costmap_image(trav: np.ndarray, threshold: float) -> np.ndarray:
    """(n, n) traversability (rows = world y up, NaN unknown) -> (n, n) uint8 image with the
    first row at the top (= the highest y), as map_server reads it."""
    img = np.full(trav.shape, UNKNOWN, np.uint8)
    known = np.isfinite(trav)
    img[known & (trav >= threshold)] = FREE
    img[known & (trav < threshold)] = OCCUPIED
    return img[::-1].copy()


def write_costmap(out_dir: str | Path, trav: np.ndarray, origin: tuple[float, float], resolution: float,
                  threshold: float = 0.5, name: str = "costmap") -> tuple[Path, Path]:
    """Write ``<name>.pgm`` (binary P5) and ``<name>.yaml`` into ``out_dir``.

    Args:
        trav: (n, n) float traversability in [0, 1], NaN unknown; row i at world
            ``y = origin_y + (i + 0.5) * resolution`` (:class:`~trav.deploy.mapping.TraversabilityMap`'s
            layout).
        origin: world ``(x, y)`` of the lower-left corner of cell (0, 0), metres.
        threshold: traversability below this is occupied.
    Returns:
        ``(pgm path, yaml path)``.
    """
    import cv2
    import yaml

    from trav.io import atomic_write_text

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pgm, yml = out / f"{name}.pgm", out / f"{name}.yaml"
    if not cv2.imwrite(str(pgm), costmap_image(np.asarray(trav, np.float64), threshold)):
        raise OSError(f"{pgm}: could not write the costmap image")
    meta = {"image": pgm.name, "mode": "trinary", "resolution": float(resolution),
            "origin": [float(origin[0]), float(origin[1]), 0.0], "negate": 0,
            "occupied_thresh": OCCUPIED_THRESH, "free_thresh": FREE_THRESH}
    atomic_write_text(yml, yaml.safe_dump(meta, sort_keys=False))
    return pgm, yml


def read_costmap(yaml_path: str | Path) -> dict:
    """Read a map_server pair back the way map_server does (trinary mode): returns the YAML's
    keys plus ``occupancy`` (n, n) int8 in ROS ``OccupancyGrid`` convention (row 0 at the
    bottom = lowest y; 0 free, 100 occupied, -1 unknown). For tests and tools."""
    import cv2
    import yaml

    yaml_path = Path(yaml_path)
    meta = yaml.safe_load(yaml_path.read_text())
    img = cv2.imread(str(yaml_path.parent / meta["image"]), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise FileNotFoundError(f"{yaml_path}: its image {meta['image']} is missing or unreadable")
    occ = (255.0 - img) / 255.0 if not meta["negate"] else img / 255.0
    grid = np.full(img.shape, -1, np.int8)
    grid[occ > meta["occupied_thresh"]] = 100
    grid[occ < meta["free_thresh"]] = 0
    return {**meta, "occupancy": grid[::-1].copy()}


def occupancy_values(trav: np.ndarray) -> np.ndarray:
    """(n, n) traversability in [0, 1] (NaN unknown) -> (n, n) int8 graded occupancy in ROS
    ``OccupancyGrid`` convention, same layout (row 0 = lowest y): ``round(100 * (1 - trav))``,
    so 0 is fully traversable, 100 not at all, -1 unknown. A cell is occupied at the map's
    threshold ``thr`` when its value exceeds ``100 * (1 - thr)`` (Nav2: ``trinary_costmap:
    false`` and ``lethal_cost_threshold`` there, docs/ros2.md). The live ``~/map`` of
    :mod:`trav.ros.node`."""
    t = np.asarray(trav, np.float64)
    out = np.full(t.shape, -1, np.int8)
    known = np.isfinite(t)
    out[known] = np.clip(np.rint(100.0 * (1.0 - t[known])), 0, 100).astype(np.int8)
    return out
