"""``future_trajectory``'s skips, each with its exact reason (the label store records it, and
``trav inspect`` counts frames by it): a frame loaded without a pose, a drive without poses,
a frame outside the trajectory's time span ("no pose"), and a frame at the drive's last pose
or one standing still ("no future motion"); and the footprint's polygons, vertex by vertex."""

from __future__ import annotations

import numpy as np
import pytest

from trav.data import Trajectory
from trav.labelers.base import SkipFrame


def _skip(seq, frame) -> str:
    from tests import labeler_scene as scene
    from trav.labelers.common import future_trajectory

    with pytest.raises(SkipFrame) as e:
        future_trajectory(seq, frame, scene.footprint())
    return str(e.value)


def test_no_pose_in_each_of_its_three_ways():
    from tests import labeler_scene as scene

    seq, _ = scene.sequence()
    frame = seq[0]
    frame.pose = None  # the drive has poses, this frame was loaded without one
    assert _skip(seq, frame) == "no pose"
    seq, _ = scene.sequence(no_poses=True)
    assert _skip(seq, seq[0]) == "no pose"
    tr = scene.trajectory()
    seq, _ = scene.sequence(traj=Trajectory(tr.times + 5.0, tr.poses))  # starts 5 s after the frame
    assert not seq.pose_valid[0]
    assert _skip(seq, seq[0]) == "no pose"


def test_no_future_motion_at_the_last_pose_and_standing_still():
    from tests import labeler_scene as scene

    tr = scene.trajectory()
    seq, _ = scene.sequence(traj=Trajectory(tr.times - tr.times[-1], tr.poses))  # ends at the frame
    assert seq.future(0, 100)[0].shape == (1, 4, 4)
    assert _skip(seq, seq[0]) == "no future motion"
    still = Trajectory(tr.times, np.tile(np.eye(4), (len(tr.times), 1, 1)))
    seq, _ = scene.sequence(traj=still)
    assert _skip(seq, seq[0]) == "no future motion"


def test_footprint_polygons_are_16_gons_by_default():
    from trav.geometry.footprint import footprint_polygons

    polys = footprint_polygons(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), 0.5)
    assert [len(p) for p in polys] == [16, 16, 4]  # two discs and the quad between them


def test_footprint_polygon_vertices_by_hand():
    """A disc's vertices start straight ahead (+x) and go counterclockwise; the quad between
    two discs spans their tangent lines; one centre is one disc."""
    from trav.geometry.footprint import footprint_polygons

    (tri,) = footprint_polygons(np.array([[1.0, 2.0, -1.0]]), 0.5, 3)
    s = 0.5 * np.sqrt(3) / 2
    np.testing.assert_allclose(tri, [[1.5, 2.0, -1.0], [0.75, 2.0 + s, -1.0], [0.75, 2.0 - s, -1.0]], atol=1e-12)
    a, b, quad = footprint_polygons(np.array([[0.0, 0.0, 0.0], [0.0, 2.0, 0.0]]), 0.5, 4)
    np.testing.assert_allclose(a, [[0.5, 0, 0], [0, 0.5, 0], [-0.5, 0, 0], [0, -0.5, 0]], atol=1e-12)
    np.testing.assert_allclose(b, a + [0.0, 2.0, 0.0], atol=1e-12)
    # driving +y: the left normal is -x
    np.testing.assert_allclose(quad, [[-0.5, 0, 0], [-0.5, 2, 0], [0.5, 2, 0], [0.5, 0, 0]], atol=1e-12)


def test_footprint_quads_of_a_bending_drive_by_hand():
    """Three centres: 5 m along (3, 4), then 0.3 m along +x (closer than the radius, still a
    quad), then 1e-7 m (no quad: the pair is one point). Each quad is ``a + p, b + p, b - p,
    a - p`` with ``p`` the left normal of its own segment, times r = 0.5."""
    from trav.geometry.footprint import footprint_polygons

    c = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.3, 4.0, 0.0], [3.3, 4.0 + 1e-7, 0.0]])
    polys = footprint_polygons(c, 0.5, 4)
    assert len(polys) == 4 + 2
    q1, q2 = polys[4], polys[5]
    p1 = 0.5 * np.array([-4.0, 3.0, 0.0]) / 5.0
    np.testing.assert_allclose(q1, [c[0] + p1, c[1] + p1, c[1] - p1, c[0] - p1], atol=1e-12)
    p2 = np.array([0.0, 0.5, 0.0])
    np.testing.assert_allclose(q2, [c[1] + p2, c[2] + p2, c[2] - p2, c[1] - p2], atol=1e-12)


def test_footprint_centres_are_float64_from_float32_poses():
    from trav.geometry.footprint import footprint_centres

    P = np.tile(np.eye(4, dtype=np.float32), (2, 1, 1))
    P[1, :3, 3] = [1.1, 2.2, 3.3]
    c = footprint_centres(P, 1.3)
    assert c.dtype == np.float64
    np.testing.assert_allclose(c, [[0.0, 0.0, -1.3], [np.float32(1.1), np.float32(2.2), float(np.float32(3.3)) - 1.3]],
                               rtol=0, atol=1e-12)
