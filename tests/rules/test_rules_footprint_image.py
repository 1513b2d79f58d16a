"""The footprint in the image minus the robot's body (``footprint_in_image``): exactly the
footprint's pixels that are not on the body, kept down to ``min_pixels`` (20) pixels and
skipped below; and ``LabelResult``'s own casts and checks (uint8 labels, float32 ``(M, 2)``
points from any array-like, errors that say what is wrong)."""

from __future__ import annotations

import numpy as np
import pytest

from trav.labelers.base import LabelResult, SkipFrame


def _frame_and_footprint():
    from tests import labeler_scene as scene
    from trav.geometry.footprint import footprint_image_mask
    from trav.labelers.common import future_trajectory

    seq, _ = scene.sequence()
    frame = seq[0]
    traj = future_trajectory(seq, frame, scene.footprint())
    fp = footprint_image_mask(frame.pose, traj.poses, frame.calib, h=1.0, r=0.5)
    return frame, traj, fp


def test_footprint_in_image_is_the_footprint_off_the_body():
    from trav.labelers.common import footprint_in_image

    frame, traj, fp = _frame_and_footprint()
    H = fp.shape[0]
    ego = np.zeros_like(fp)
    ego[int(0.8 * H):] = True  # the body along the image's bottom, over the near footprint
    assert (fp & ego).sum() > 50 and (fp & ~ego).sum() > 50
    frame.ego_mask = ego
    got = footprint_in_image(frame, traj, h=1.0, r=0.5)
    np.testing.assert_array_equal(got, fp & ~ego)
    frame.ego_mask = None
    np.testing.assert_array_equal(footprint_in_image(frame, traj, h=1.0, r=0.5), fp)


def test_footprint_in_image_keeps_20_pixels_and_skips_19():
    from trav.labelers.common import footprint_in_image

    frame, traj, fp = _frame_and_footprint()
    v, u = np.nonzero(fp)
    for n, kept in [(20, True), (19, False)]:
        ego = np.ones_like(fp)
        ego[v[:n], u[:n]] = False  # the body everywhere but n footprint pixels
        frame.ego_mask = ego
        if kept:
            assert footprint_in_image(frame, traj, h=1.0, r=0.5).sum() == n
        else:
            with pytest.raises(SkipFrame, match="^footprint not in view$"):
                footprint_in_image(frame, traj, h=1.0, r=0.5)
    frame.ego_mask = ego  # 19 pixels are enough when asked for 19
    assert footprint_in_image(frame, traj, h=1.0, r=0.5, min_pixels=19).sum() == 19


def test_label_result_casts_what_it_is_given():
    res = LabelResult(dense=[[0.0, 1.0], [255.0, 1.0]], sparse_uv=[1, 2, 3.5, 4], sparse_labels=[[1], [0]])
    assert res.dense.dtype == np.uint8 and res.dense.tolist() == [[0, 1], [255, 1]]
    assert res.sparse_uv.dtype == np.float32 and res.sparse_uv.tolist() == [[1.0, 2.0], [3.5, 4.0]]
    assert res.sparse_labels.dtype == np.uint8 and res.sparse_labels.tolist() == [1, 0]
    empty = LabelResult(np.zeros((3, 4), np.int64))
    assert empty.sparse_uv.shape == (0, 2) and empty.sparse_uv.dtype == np.float32
    assert empty.sparse_labels.shape == (0,) and empty.sparse_labels.dtype == np.uint8


def test_label_result_says_what_is_wrong():
    with pytest.raises(ValueError, match=r"LabelResult.dense must be \(H, W\), got \(2, 3, 1\)"):
        LabelResult(np.zeros((2, 3, 1)))
    with pytest.raises(ValueError, match="3 sparse points but 2 sparse labels"):
        LabelResult(np.zeros((2, 3)), sparse_uv=np.zeros((3, 2)), sparse_labels=[0, 1])
