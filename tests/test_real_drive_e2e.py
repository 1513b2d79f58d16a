"""Issue 11's "Done when": a real-format folder drive, written here, with NaN no-returns, a LiDAR
pitched 15 degrees down with ``T_base_lidar``, an ego mask and a fisheye (equidistant) camera
runs ``stages=[inspect,label]`` end to end."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import yaml
from hydra import compose, initialize_config_dir
from scipy.spatial.transform import Rotation

from trav.labelers.store import LabelStore
from trav.run import CONF_DIR, run
from trav.stages.label import store_root_of

W, H = 160, 96
K = np.array([[55.0, 0, 80.0], [0, 55.0, 48.0], [0, 0, 1]])
D = np.array([0.02, -0.01, 0.0, 0.0])  # equidistant k1..k4
R_CAM_BASE = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0]], dtype=np.float64)
CAM_HEIGHT, LIDAR_HEIGHT, PITCH_DEG = 0.8, 1.2, 15.0
EGO_ROW = 82  # rows below this show the robot's bonnet
ROAD_HALF_WIDTH = 2.5
BOX = ((7.0, 8.0), (1.0, 2.0), 0.6)  # x range, y range, height (m), on the road's left side


def se3(R=np.eye(3), t=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


T_BASE_LIDAR = se3(Rotation.from_euler("y", PITCH_DEG, degrees=True).as_matrix(), (0.1, 0.0, LIDAR_HEIGHT))
T_CAM_BASE = se3(R_CAM_BASE, -R_CAM_BASE @ np.array([0.3, 0.0, CAM_HEIGHT]))


def render(x0: float) -> tuple[np.ndarray, np.ndarray]:
    """(image RGB, gt) of the fisheye camera with the robot at world x = x0: rays through
    every pixel (cv2.fisheye.undistortPoints) hit the ground plane; the road is grey (GT 1),
    the box brown and the sky blue (GT 0), the grass green (flat, so GT 255: ambiguous), the
    bonnet dark and the corners beyond the lens black."""
    uv = np.stack(np.meshgrid(np.arange(W), np.arange(H)), -1).reshape(-1, 1, 2).astype(np.float64)
    xy = cv2.fisheye.undistortPoints(uv, K, D).reshape(-1, 2)
    d_cam = np.concatenate([xy, np.ones((len(xy), 1))], 1)
    R_base_cam = R_CAM_BASE.T
    d = d_cam @ R_base_cam.T
    o = np.array([0.3, 0.0, CAM_HEIGHT])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d[:, 2] < -1e-6, -o[2] / d[:, 2], np.inf)
        hit = o + t[:, None] * d
    lens = np.degrees(np.arctan(np.hypot(xy[:, 0], xy[:, 1]))) < 85  # inside the lens circle
    img = np.empty((len(d), 3))
    gt = np.full(len(d), 255, np.uint8)
    sky = ~np.isfinite(t) | (t > 60)
    road = ~sky & (np.abs(hit[:, 1]) < ROAD_HALF_WIDTH)
    gx = hit[:, 0] + x0
    box = ~sky & (gx > BOX[0][0]) & (gx < BOX[0][1]) & (hit[:, 1] > BOX[1][0]) & (hit[:, 1] < BOX[1][1])
    img[:] = (120, 170, 230)
    img[~sky] = (60, 140, 60)
    img[road] = (128, 128, 128)
    img[box] = (110, 70, 40)
    gt[:] = 0
    gt[~sky & ~road] = 255
    gt[road & ~box] = 1
    img[~lens] = 0
    gt[~lens] = 255
    rng = np.random.default_rng(int(x0 * 10))
    img = np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8).reshape(H, W, 3)
    img[EGO_ROW:] = (30, 30, 35)  # the bonnet
    return img, gt.reshape(H, W)


def scan(x0: float, rng: np.random.Generator) -> np.ndarray:
    """An organised-cloud-like scan in the pitched LiDAR frame: ground and box points plus
    NaN and zero no-return records (interleaved, as a driver writes them)."""
    n = 3000
    x, y = rng.uniform(0.5, 20.0, n), rng.uniform(-8.0, 8.0, n)
    z = np.zeros(n)
    gx = x + x0
    on_box = (gx > BOX[0][0]) & (gx < BOX[0][1]) & (y > BOX[1][0]) & (y < BOX[1][1])
    z[on_box] = BOX[2]
    p_base = np.stack([x, y, z], 1)
    p = (p_base - T_BASE_LIDAR[:3, 3]) @ T_BASE_LIDAR[:3, :3]
    rec = np.concatenate([p, rng.uniform(0, 1, (n, 1))], 1).astype(np.float32)
    full = np.full((n + 1200, 4), np.nan, np.float32)  # 1000 NaN no-returns ...
    slot = rng.permutation(len(full))
    full[slot[:n]] = rec
    full[slot[n : n + 200]] = 0.0  # ... and 200 zero ones
    return full


def write_drive(root: Path, n_frames: int = 3) -> Path:
    seq = root / "s0"
    for sub in ("images", "lidar", "gt"):
        (seq / sub).mkdir(parents=True, exist_ok=True)
    (root / "splits.yaml").write_text(yaml.safe_dump({"train": ["s0"], "test": ["s0"]}))
    (seq / "calib.yaml").write_text(yaml.safe_dump({
        "K": K.tolist(), "T_cam_lidar": (T_CAM_BASE @ T_BASE_LIDAR).tolist(), "image_size": [W, H],
        "distortion_model": "equidistant", "dist": D.tolist(), "T_base_lidar": T_BASE_LIDAR.tolist()}))
    ego = np.zeros((H, W), np.uint8)
    ego[EGO_ROW:] = 255
    cv2.imwrite(str(seq / "ego_mask.png"), ego)
    stamps = np.arange(n_frames) * 0.5
    (seq / "frames.txt").write_text("".join(f"{i:04d} {t:.3f}\n" for i, t in enumerate(stamps)))
    t = np.arange(0.0, stamps[-1] + 12.0, 0.1)  # 1 m/s along world x, T_world_lidar in TUM rows
    q = Rotation.from_matrix(T_BASE_LIDAR[:3, :3]).as_quat()
    rows = [[ti, ti + T_BASE_LIDAR[0, 3], T_BASE_LIDAR[1, 3], T_BASE_LIDAR[2, 3], *q] for ti in t]
    np.savetxt(seq / "poses.txt", np.array(rows), fmt="%.9f")
    rng = np.random.default_rng(0)
    for i, ts in enumerate(stamps):
        img, gt = render(float(ts))
        cv2.imwrite(str(seq / "images" / f"{i:04d}.png"), img[..., ::-1])
        cv2.imwrite(str(seq / "gt" / f"{i:04d}.png"), gt)
        scan(float(ts), rng).tofile(seq / "lidar" / f"{i:04d}.bin")
    return root


def test_real_format_drive_inspect_and_label(tmp_path: Path):
    root = write_drive(tmp_path / "drive")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            "dataset=folder", f"dataset.root={root}", "stages=[inspect,label]", "labeler=ours",
            "segmenter=opencv", "features=effnet_lite0", f"paths.labels_dir={tmp_path / 'labels'}",
            "inspect.num_frames=1", "inspect.contact_sheet=0", "label.figures=1",
            "dataset.footprint.radius=0.6"])
    out = tmp_path / "run"
    m = run(cfg, out)
    assert m["data/no_return_share"] == 1200 / 4200  # NaN and zero records, dropped and counted
    assert m["data/points_in_view"] > 100
    assert m["label/frames_labelled"] == 3 and m["label/frames_skipped"] == 0, m
    # the pitched LiDAR, the fisheye and the base frame agree: the label finds the road
    assert m["label/precision"] > 0.8 and m["label/recall"] > 0.5, m
    assert json.loads((out / "metrics.json").read_text()) == m
    assert (out / "figures" / "inspect_s0_0000.png").is_file()
    store = LabelStore(store_root_of(out))
    for key in store.labelled():
        res = store.load(key)
        assert res.dense.shape == (H, W) and (res.dense[EGO_ROW:] == 255).all()  # the bonnet: ignored
        assert len(res.sparse_uv) and (res.sparse_uv[:, 1] < EGO_ROW - 0.5).all()
        assert not res.debug["footprint"][EGO_ROW:].any()
