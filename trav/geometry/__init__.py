"""Geometry core: transforms, projection, footprints, per-point terrain terms, sampling.

Frames follow :mod:`trav.data`: LiDAR x fwd / y left / z up, OpenCV camera, ``T_a_b`` maps
``b`` into ``a``.
"""

from trav.geometry.footprint import (
    BevGrid,
    footprint_bev_mask,
    footprint_centres,
    footprint_image_mask,
    footprint_polygons,
    points_in_mask_bev,
)
from trav.geometry.projection import (
    Projection,
    fov_radius,
    in_field_of_view,
    pixel_lookup,
    project_camera_points,
    project_points,
)
from trav.geometry.sampling import farthest_point_sampling
from trav.geometry.terrain import geometric_baseline, geometric_score, step_slope, t_geo, t_geo_unit
from trav.geometry.transforms import geometry_points, invert_se3, transform_points

__all__ = [
    "BevGrid",
    "Projection",
    "farthest_point_sampling",
    "fov_radius",
    "in_field_of_view",
    "footprint_bev_mask",
    "footprint_centres",
    "footprint_image_mask",
    "footprint_polygons",
    "geometric_baseline",
    "geometric_score",
    "geometry_points",
    "invert_se3",
    "pixel_lookup",
    "points_in_mask_bev",
    "project_camera_points",
    "project_points",
    "step_slope",
    "t_geo",
    "t_geo_unit",
    "transform_points",
]
