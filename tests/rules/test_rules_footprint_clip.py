"""The image footprint's near-plane clip and its defaults: ``clip_polygon_near`` cuts a
polygon at ``z = near`` (its crossing points worked out by hand, and exactly on the plane, never
a rounding step in front of it), and ``footprint_image_mask``'s defaults (16-sided discs, a
0.1 m near plane, edges split in 8 under distortion) are the ones written, each of which
changes the mask of a distorted camera; and a footprint of triangles is drawn."""

from __future__ import annotations

import numpy as np

from trav.geometry.footprint import clip_polygon_near, clip_polygon_plane


def test_clip_polygon_near_cuts_a_triangle_at_the_plane():
    # A = (0, 0, -1) behind, B = (2, 0, 1) and C = (-2, 0, 1) in front: edge AB is x = z + 1,
    # CA is x = -(z + 1), so at z = 0.1 they cross at x = +-1.1
    tri = np.array([[0.0, 0.0, -1.0], [2.0, 0.0, 1.0], [-2.0, 0.0, 1.0]])
    out = clip_polygon_near(tri, 0.1)
    want = [[1.1, 0.0, 0.1], [2.0, 0.0, 1.0], [-2.0, 0.0, 1.0], [-1.1, 0.0, 0.1]]
    np.testing.assert_allclose(out, want, atol=1e-12)
    assert clip_polygon_near(tri, 1.5).shape == (0, 3)  # wholly behind the plane
    front = tri + [0.0, 0.0, 2.0]
    np.testing.assert_array_equal(clip_polygon_near(front, 0.1), front)  # wholly in front


def test_clip_polygon_near_puts_crossings_exactly_on_the_plane():
    rng = np.random.default_rng(7)
    near = 0.1
    rounded_in_front = 0
    for _ in range(300):
        poly = rng.uniform(-3.0, 3.0, size=(6, 3))
        out = clip_polygon_near(poly, near)
        assert len(out) == 0 or out[:, 2].min() >= near
        raw = clip_polygon_plane(poly, np.array([0.0, 0.0, 1.0]), near)
        rounded_in_front += int(len(raw) > 0 and raw[:, 2].min() < near)
    assert rounded_in_front > 10  # the interpolation alone does land a rounding step short


def _mask(down: bool = False, **kw) -> np.ndarray:
    """The footprint of a robot 2.5 m ahead (one disc, 0.5 m radius, about 140 px across) in a
    640 x 480 camera 1 m up with barrel distortion; ``down``: the same camera looking straight
    down at a robot 0.3 m ahead (the disc 1 m in front of the lens)."""
    from tests.conftest import forward_calib_dict
    from trav.data import Calib
    from trav.geometry.footprint import footprint_image_mask

    d = forward_calib_dict(640, 480, 400.0)
    T = np.array(d["T_cam_lidar"])
    if down:  # camera x = -y, y = -x, z = -z of the LiDAR: it looks at the ground
        T = np.eye(4)
        T[:3, :3] = [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
    calib = Calib(np.array(d["K"]), T, (640, 480), dist=np.array([-0.3, 0.08, 0.0, 0.0, 0.0]),
                  lidar_height=1.0)
    pose = np.eye(4)
    pose[0, 3] = 0.3 if down else 2.5
    return footprint_image_mask(np.eye(4), pose[None], calib, h=1.0, r=0.5, **kw)


def test_footprint_image_mask_defaults_are_16_sides_near_0_1_densify_8():
    for down in (False, True):
        default = _mask(down)
        np.testing.assert_array_equal(default, _mask(down, n_sides=16, near=0.1, densify=8))
        assert default.sum() > 2000
    assert not _mask(True, near=1.1).any()  # the disc is 1 m from the lens: behind that plane
    default = _mask()
    for other in ({"n_sides": 17}, {"densify": 9}):
        assert (_mask(**other) != default).sum() > 0, other
    assert (_mask(densify=2) != _mask(densify=1)).sum() > 0  # 2 already bends the edges


def test_a_footprint_of_triangles_is_drawn():
    """Discs with 3 sides: every polygon that reaches the image is a triangle, and each is
    filled (a triangle is a polygon, the smallest)."""
    from tests.conftest import forward_calib_dict
    from trav.data import Calib
    from trav.geometry.footprint import footprint_centres, footprint_image_mask, footprint_polygons
    from trav.geometry.projection import project_camera_points
    from trav.geometry.transforms import transform_points

    d = forward_calib_dict(320, 240, 200.0)
    calib = Calib(np.array(d["K"]), np.array(d["T_cam_lidar"]), (320, 240))
    pose = np.eye(4)
    pose[0, 3] = 3.0
    got = footprint_image_mask(np.eye(4), pose[None], calib, h=1.0, r=0.5, n_sides=3)
    (tri,) = footprint_polygons(footprint_centres(pose[None], 1.0), 0.5, 3)
    uv = project_camera_points(transform_points(calib.T_cam_lidar, tri), calib)
    c = np.rint(uv.mean(axis=0)).astype(int)
    assert got[c[1], c[0]]  # the centroid of the drawn triangle
    lo, hi = np.floor(uv.min(axis=0)).astype(int), np.ceil(uv.max(axis=0)).astype(int)
    v, u = np.nonzero(got)
    assert got.sum() > 200 and u.min() >= lo[0] and u.max() <= hi[0] and v.min() >= lo[1] and v.max() <= hi[1]
