"""trav.ros.play's reading of a drive, without the middleware: a folder drive's frames and
odometry in time order (poses as the node reads them back), and a ROS 1 / ROS 2 bag through
trav's bag reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.conftest import write_folder_drive
from trav.errors import DataError
from trav.ros.play import bag_events, folder_events


def test_a_folder_drive_plays_its_frames_and_odometry_in_order(tmp_path):
    root = write_folder_drive(tmp_path / "drive", seqs=("s0",), n_frames=4)
    for drive in (root, root / "s0"):  # the dataset root or the sequence folder
        ev = folder_events(drive, None, margin=0.2)
        times = [t for t, _, _ in ev]
        assert times == sorted(times)
        frames = [(t, load()) for t, kind, load in ev if kind == "frame"]
        odom = [(t, load()) for t, kind, load in ev if kind == "odom"]
        assert [f.frame_id for _, f in frames] == ["0000", "0001", "0002", "0003"]
        assert odom[0][0] == pytest.approx(0.0) and odom[-1][0] == pytest.approx(1.7)  # 1.5 s + margin
        # no T_base_lidar in this calib: the odometry is the LiDAR's pose (as the node reads it)
        t, f = frames[2]
        T = next(T for s, T in odom if abs(s - t) < 1e-9)
        np.testing.assert_allclose(T, f.pose, atol=1e-12)
    with pytest.raises(DataError, match="no sequence 'nope'"):
        folder_events(root, "nope", 0.2)


@pytest.mark.parametrize("ros", [1, 2])
def test_a_bag_plays_through_the_bag_reader(tmp_path, ros):
    pytest.importorskip("rosbags")
    from tests.test_import_bag import N_FRAMES, Scene, write_bag

    scene = Scene()
    bag = write_bag(tmp_path / ("drive.bag" if ros == 1 else "drive"), scene, ros)
    ev = bag_events([Path(bag)], "/camera/image", "/lidar", "/odom")
    kinds = [k for _, k, _ in ev]
    assert kinds.count("cloud") == N_FRAMES and kinds.count("image") == len(scene.t_image)
    assert kinds.count("odom") == len(scene.t_odom)
    first_cloud = next(load for _, k, load in ev if k == "cloud")()
    np.testing.assert_allclose(first_cloud[:, :3], scene.clouds[0][:, :3])
    rgb = next(load for _, k, load in ev if k == "image")()
    np.testing.assert_array_equal(rgb, scene.images[0])
    with pytest.raises(DataError, match="not in the bag"):
        bag_events([Path(bag)], "/camera/image", "/nope", "/odom")
