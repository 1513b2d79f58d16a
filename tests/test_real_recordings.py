"""What real robots record (issue 11 A): tilted LiDARs with ``T_base_lidar``, fisheye lenses and
the field-of-view guard, the robot's own body in the image. Scenes are made by the tests."""

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from trav.data import Calib, Frame
from trav.geometry import (
    BevGrid,
    footprint_bev_mask,
    footprint_centres,
    footprint_image_mask,
    fov_radius,
    geometry_points,
    project_points,
)
from trav.labelers.base import LabelResult
from trav.labelers.common import FutureTrajectory, points_in_footprint_bev, project_scan
from trav.labelers.geometric import ours_point_scores, ralcf_point_scores

H_LIDAR = 1.0
R_CAM_LIDAR = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0]], dtype=np.float64)


def se3(R=np.eye(3), t=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def pitched(deg: float) -> np.ndarray:
    """T_base_lidar of a LiDAR H_LIDAR above the ground, pitched down by ``deg`` (its x axis
    points below the horizon)."""
    return se3(Rotation.from_euler("y", deg, degrees=True).as_matrix(), (0.0, 0.0, H_LIDAR))


def base_scene(rng: np.random.Generator, n: int = 12000) -> np.ndarray:
    """(N, 3) points in the base frame: flat ground, a 0.4 m box and a 25-degree ramp. Points
    within 1e-3 of a 0.2 m cell border are dropped so float32 rounding never moves a point to
    another step/slope cell."""
    x, y = rng.uniform(1.0, 20.0, n), rng.uniform(-6.0, 6.0, n)
    z = np.zeros(n)
    box = (np.abs(x - 8.5) < 0.6) & (np.abs(y) < 1.0)
    z[box] = 0.4
    ramp = (x > 12) & (x < 16) & (y > 2) & (y < 5)
    z[ramp] = (x[ramp] - 12) * np.tan(np.radians(25))
    frac = np.stack([x, y], 1) / 0.2 % 1.0
    ok = ((frac > 1e-3) & (frac < 1 - 1e-3)).all(1)
    return np.stack([x, y, z], 1)[ok]


def scan_from(T_base_lidar: np.ndarray, pts_base: np.ndarray) -> np.ndarray:
    p = (pts_base - T_base_lidar[:3, 3]) @ T_base_lidar[:3, :3]  # inv(T) @ p
    return np.concatenate([p, np.zeros((len(p), 1))], 1).astype(np.float32)


def drive(T_base_lidar: np.ndarray, pts_base: np.ndarray, *, base_frame: bool = True):
    """A frame at the origin of a drive along base x (0.5 m per pose), scanned by a LiDAR
    mounted at ``T_base_lidar``; ``base_frame=False`` leaves it out of the calibration."""
    # a level camera 0.2 m below the LiDAR, looking forward: T_cam_lidar = T_cam_base @ T_base_lidar
    T_cam_base = se3(R_CAM_LIDAR, -R_CAM_LIDAR @ np.array([0.0, 0.0, H_LIDAR - 0.2]))
    K = np.array([[200.0, 0, 160], [0, 200.0, 96], [0, 0, 1]])
    calib = Calib(K, T_cam_base @ T_base_lidar, (320, 192),
                  T_base_lidar=T_base_lidar if base_frame else None)
    poses = np.stack([se3(t=(0.5 * i, 0.0, 0.0)) @ T_base_lidar for i in range(30)])
    frame = Frame(np.zeros((192, 320, 3), np.uint8), scan_from(T_base_lidar, pts_base), calib,
                  poses[0], 0.0, "s", 0, "0")
    return frame, FutureTrajectory(poses, np.arange(30) * 0.5)


def t_geo_of(frame: Frame, traj: FutureTrajectory) -> np.ndarray:
    in_fp = points_in_footprint_bev(frame, traj, h=H_LIDAR, r=0.6)
    assert in_fp.sum() > 100
    return np.asarray(ours_point_scores(geometry_points(frame.points, frame.calib), in_fp)["t_geo"])


def test_pitched_lidar_gives_the_level_scan_t_geo():
    """The issue's test: the same scene scanned by a LiDAR pitched 20 degrees gives the same
    T_geo per point as the level scan, once the calibration says how the LiDAR is mounted."""
    pts = base_scene(np.random.default_rng(0))
    level = t_geo_of(*drive(pitched(0.0), pts))
    tilted = t_geo_of(*drive(pitched(20.0), pts))
    assert np.isfinite(level).mean() > 0.95
    np.testing.assert_allclose(tilted, level, atol=1e-4, equal_nan=True)  # float32 scans
    # the box and the ramp stand out, the ground does not
    edge = (np.abs(np.abs(pts[:, 0] - 8.5) - 0.6) < 0.1) & (np.abs(pts[:, 1]) < 0.8)
    ramp = (pts[:, 0] > 12.5) & (pts[:, 0] < 15.5) & (pts[:, 1] > 2.5) & (pts[:, 1] < 4.5)
    ground = (pts[:, 0] < 6) & (np.abs(pts[:, 1]) < 3)
    assert np.nanmean(level[ground]) > 0.95
    assert np.nanmean(level[edge]) < 0.5 and np.nanmean(level[ramp]) < 0.2
    # without T_base_lidar the tilted scan reads the flat ground as a 20-degree slope
    frame, traj = drive(pitched(20.0), pts, base_frame=False)
    in_fp = points_in_footprint_bev(frame, traj, h=H_LIDAR, r=0.6)
    wrong = np.asarray(ours_point_scores(frame.points, in_fp)["t_geo"])
    assert np.nanmax(np.abs(wrong - level)) > 0.2


def test_ralcf_heights_in_base_frame():
    pts = base_scene(np.random.default_rng(1))
    out = []
    for deg in (0.0, 20.0):
        frame, traj = drive(pitched(deg), pts)
        in_fp = points_in_footprint_bev(frame, traj, h=H_LIDAR, r=0.6)
        out.append(ralcf_point_scores(geometry_points(frame.points, frame.calib), in_fp, traj.poses,
                                      frame.pose, h=H_LIDAR, T_base_lidar=frame.calib.T_base_lidar))
    np.testing.assert_allclose(out[1], out[0], atol=1e-4, equal_nan=True)


def test_footprint_centres_and_bev_in_base_frame():
    Tb = pitched(20.0) @ se3(Rotation.from_euler("z", 90, degrees=True).as_matrix())  # and turned left
    poses = np.stack([se3(t=(i, 0.0, 0.0)) @ Tb for i in range(5)])
    c = footprint_centres(poses, h=123.0, T_base_lidar=Tb)  # h unused: the base origin is the ground
    np.testing.assert_allclose(c, np.stack([np.arange(5), np.zeros(5), np.zeros(5)], 1), atol=1e-12)
    grid = BevGrid((-2.0, 8.0), (-3.0, 3.0), 0.1)
    bev = footprint_bev_mask(poses[0], poses, grid, h=H_LIDAR, r=0.5, T_base_lidar=Tb)
    rows, cols = np.nonzero(bev)
    x = grid.x_range[0] + (rows + 0.5) * grid.resolution
    y = grid.y_range[0] + (cols + 0.5) * grid.resolution
    # straight ahead in the base frame (x 0..4), not sideways as in the turned LiDAR frame
    assert x.max() == pytest.approx(4.5, abs=0.2) and np.abs(y).max() == pytest.approx(0.5, abs=0.15)


# ---- camera models and the field-of-view guard ----------------------------------------------

K300 = np.array([[300.0, 0, 320], [0, 300.0, 240], [0, 0, 1]])


def ray(deg: float, az: float = 0.0, dist: float = 5.0) -> np.ndarray:
    a, b = np.radians(deg), np.radians(az)
    return dist * np.array([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)])


@pytest.mark.parametrize("model", ["plumb_bob", "equidistant"])
def test_issue_example_56_degrees_is_outside_the_view(model):
    """f=300, k1=-0.4, 640x480: OpenCV folds a point 56 degrees off-axis back into the image;
    the guard makes it invalid, while points well inside stay valid and land where the lens
    model puts them."""
    calib = Calib(K300, np.eye(4), (640, 480), dist=[-0.4, 0, 0, 0], distortion_model=model)
    far = ray(56.0)
    if model == "plumb_bob":
        u, _ = cv2.projectPoints(far[None], np.zeros(3), np.zeros(3), K300, np.array([-0.4, 0, 0, 0.0]))[0][0, 0]
        assert 0 <= u < 640  # the fold the guard is for
    pts = np.stack([far, ray(56.0, 45.0), ray(20.0), ray(30.0, 120.0)])
    proj = project_points(pts, calib)
    assert proj.valid.tolist() == [False, False, True, True]
    if model == "equidistant":
        ref = cv2.fisheye.projectPoints(pts[2:, None], np.zeros(3), np.zeros(3), K300,
                                        np.array([-0.4, 0, 0, 0.0]))[0].reshape(-1, 2)
    else:
        ref = cv2.projectPoints(pts[2:], np.zeros(3), np.zeros(3), K300, np.array([-0.4, 0, 0, 0.0]))[0].reshape(-1, 2)
    np.testing.assert_allclose(proj.uv[2:], ref, atol=1e-9)


def test_fov_radius_of_each_model():
    pin = Calib(K300, np.eye(4), (640, 480))
    assert fov_radius(pin) == np.inf  # no distortion, no fold
    mild = Calib(K300, np.eye(4), (640, 480), dist=[0.05, 0, 0, 0])
    assert fov_radius(mild) == np.inf  # pincushion: monotonic at every angle
    k1 = Calib(K300, np.eye(4), (640, 480), dist=[-0.4, 0, 0, 0])
    # r (1 - 0.4 r^2) peaks at r = sqrt(1 / 1.2)
    assert fov_radius(k1) == pytest.approx(np.sqrt(1 / 1.2), rel=2e-3)
    fish = Calib(K300, np.eye(4), (640, 480), distortion_model="equidistant")
    assert fish.dist.tolist() == [0, 0, 0, 0]  # the ideal equidistant lens: r = f theta
    uv = project_points(ray(60.0)[None], fish).uv[0]
    assert uv[0] == pytest.approx(320 + 300 * np.radians(60.0), abs=1e-6)
    rational = Calib(K300, np.eye(4), (640, 480), dist=[-0.4, 0, 0, 0, 0, 0.5, 0, 0])
    r = np.linspace(0, 2, 200001)
    peak = r[np.argmax(r * (1 - 0.4 * r**2) / (1 + 0.5 * r**2))]  # where r_d stops increasing
    assert fov_radius(rational) == pytest.approx(peak, rel=2e-3)
    with pytest.raises(ValueError, match="distortion_model"):
        Calib(K300, np.eye(4), (640, 480), distortion_model="kannala")


def test_footprint_beyond_the_field_of_view_is_not_folded_into_the_image(monkeypatch):
    """A footprint far to the side of a strongly distorted camera (48-72 degrees off-axis, the
    lens model folds back beyond 42): without the guard its polygons fold into the image;
    with it nothing is drawn, while a footprint straight ahead still is."""
    import trav.geometry.footprint as fpmod

    calib = Calib(K300, se3(R_CAM_LIDAR), (640, 480), dist=[-0.4, 0, 0, 0])
    T0 = se3(t=(0, 0, 1.0))
    side = np.stack([se3(t=(2.0 + 0.3 * i, 6.0, 1.0)) for i in range(10)])
    assert footprint_image_mask(T0, side, calib, h=1.0, r=0.4).sum() == 0
    with monkeypatch.context() as m:
        m.setattr(fpmod, "fov_radius", lambda calib: np.inf)  # main's behaviour: no guard
        assert footprint_image_mask(T0, side, calib, h=1.0, r=0.4).sum() > 100
    ahead = np.stack([se3(t=(3.0 + 0.5 * i, 0.0, 1.0)) for i in range(10)])
    assert footprint_image_mask(T0, ahead, calib, h=1.0, r=0.4).sum() > 500


def test_calib_yaml_round_trip_new_keys(tmp_path: Path):
    from trav.datasets.folder import read_calib_yaml, write_calib_yaml
    from trav.io import DataError

    c = Calib(K300, se3(R_CAM_LIDAR), (640, 480), dist=[-0.1, 0.01, 0.0, 0.0],
              T_base_lidar=pitched(20.0), distortion_model="equidistant")
    write_calib_yaml(tmp_path / "calib.yaml", c)
    back = read_calib_yaml(tmp_path / "calib.yaml")
    assert back.distortion_model == "equidistant"
    np.testing.assert_allclose(back.T_base_lidar, c.T_base_lidar)
    np.testing.assert_allclose(back.dist, c.dist)
    data = yaml.safe_load((tmp_path / "calib.yaml").read_text())
    data["distortion_model"] = "kannala_brandt"
    (tmp_path / "calib.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(DataError, match=r"calib\.yaml.*distortion_model"):
        read_calib_yaml(tmp_path / "calib.yaml")
    data["distortion_model"] = "equidistant"
    data["T_base_lidar"] = (2 * np.eye(4)).tolist()
    (tmp_path / "calib.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(DataError, match=r"calib\.yaml.*T_base_lidar"):
        read_calib_yaml(tmp_path / "calib.yaml")


# ---- the robot's own body ---------------------------------------------------------------------

def test_label_result_without_ego():
    ego = np.zeros((4, 6), bool)
    ego[3] = True
    res = LabelResult(np.ones((4, 6), np.uint8), np.array([[1.0, 1.0], [2.0, 3.0], [5.2, 2.6]]),
                      np.array([1, 0, 1]))
    out = res.without_ego(ego)
    assert (out.dense[3] == 255).all() and (out.dense[:3] == 1).all()
    assert out.sparse_uv.tolist() == [[1.0, 1.0]] and out.sparse_labels.tolist() == [1]
    assert res.without_ego(None) is res


def test_projected_points_on_the_body_are_not_valid():
    calib = Calib(K300, se3(R_CAM_LIDAR), (640, 480))
    pts = np.array([[5.0, 0.0, -1.0, 0], [5.0, 0.0, 0.5, 0]], np.float32)  # below / above centre
    ego = np.zeros((480, 640), bool)
    ego[300:] = True  # the bonnet in the bottom rows
    frame = Frame(np.zeros((480, 640, 3), np.uint8), pts, calib, None, 0.0, "s", 0, "0", ego_mask=ego)
    assert project_points(pts, calib).valid.all()
    assert project_scan(frame).valid.tolist() == [False, True]


def test_folder_ego_mask(folder_drive: Path):
    from trav.datasets.folder import FolderDataset
    from trav.io import DataError

    ego = np.zeros((48, 64), np.uint8)
    ego[40:] = 255
    cv2.imwrite(str(folder_drive / "s0" / "ego_mask.png"), ego)
    (seq,) = FolderDataset(root=str(folder_drive), sequences=["s0"]).sequences()
    f = seq[0]
    assert f.ego_mask.dtype == bool and f.ego_mask[40:].all() and not f.ego_mask[:40].any()
    assert (f.gt[40:] == 255).all() and (f.gt[30:40] == 1).all()  # the body is ignored in the GT
    cv2.imwrite(str(folder_drive / "s0" / "ego_mask.png"), ego[:, :32])
    with pytest.raises(DataError, match=r"ego_mask\.png.*32x48.*image_size"):
        FolderDataset(root=str(folder_drive), sequences=["s0"]).sequences()
    ego[0, 0] = 1
    cv2.imwrite(str(folder_drive / "s0" / "ego_mask.png"), ego)
    with pytest.raises(DataError, match=r"ego_mask\.png.*0 \(scene\) or 255"):
        FolderDataset(root=str(folder_drive), sequences=["s0"]).sequences()


def test_datamodule_ignores_the_body(folder_drive: Path):
    from trav.datasets.datamodule import LabelledFrames
    from trav.datasets.folder import FolderDataset

    ego = np.zeros((48, 64), np.uint8)
    ego[36:] = 255
    cv2.imwrite(str(folder_drive / "s1" / "ego_mask.png"), ego)
    (seq,) = FolderDataset(root=str(folder_drive), sequences=["s1"]).sequences()
    item = LabelledFrames([seq], None, image_size=(32, 24), mean=(0, 0, 0), std=(1, 1, 1))[0]
    assert (item["gt"][18:] == 255).all() and (item["gt"][12:18] == 1).all()


# ---- RELLIS-3D's backward-facing Ouster -----------------------------------------------------

def test_rellis_sample_base_frame_faces_the_camera(shared_dir: Path):
    from trav.datasets.rellis import RellisDataset

    root = shared_dir / "data" / "rellis-3d-sample"
    if not root.is_dir():
        pytest.skip(f"RELLIS-3D sample not found at {root}")
    for rotate in (False, True):
        ds = RellisDataset(root=str(root), rotate_lidar_180=rotate, base_height=1.2)
        f = ds.sequences("all")[0][0]
        proj = project_points(f.points, f.calib)
        g = geometry_points(f.points, f.calib)
        # the camera looks forward in the base frame whichever frame the scans are kept in
        assert (g[proj.valid, 0] > 0).all()
        near = proj.valid & (np.hypot(g[:, 0], g[:, 1]) < 6)
        assert abs(np.median(g[near, 2])) < 0.15  # the ground in view is at base z ~ 0
    raw = RellisDataset(root=str(root), rotate_lidar_180=False).sequences("all")[0][0]
    assert raw.calib.T_base_lidar is None and (raw.points[project_points(raw.points, raw.calib).valid, 0] < 0).all()


def test_height_comes_from_the_base_frame():
    from trav.stages.context import Footprint

    fp = Footprint(sensor_height=5.0, radius=0.5, n_future=10)
    assert fp.height_for(Calib(K300, np.eye(4), (640, 480))) == 5.0
    assert fp.height_for(Calib(K300, np.eye(4), (640, 480), lidar_height=3.0)) == 3.0
    calib = Calib(K300, np.eye(4), (640, 480), T_base_lidar=pitched(20.0), lidar_height=3.0)
    assert fp.height_for(calib) == pytest.approx(H_LIDAR)


def test_ros_intrinsics_keep_the_fisheye_model(tmp_path: Path):
    from trav.tools.bag_calib import load_intrinsics_yaml

    (tmp_path / "ost.yaml").write_text(yaml.safe_dump({
        "image_width": 640, "image_height": 480, "camera_matrix": {"data": K300.ravel().tolist()},
        "distortion_model": "equidistant", "distortion_coefficients": {"data": [-0.02, 0.003, 0.0, 0.0]}}))
    K, dist, size, model = load_intrinsics_yaml(tmp_path / "ost.yaml")
    assert model == "equidistant" and size == (640, 480) and dist.tolist() == [-0.02, 0.003, 0.0, 0.0]
    assert Calib(K, np.eye(4), size, dist, distortion_model=model).is_fisheye
