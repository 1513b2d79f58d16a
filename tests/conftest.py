"""Shared fixtures: a tiny drive in the folder format, written by the test itself."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("WANDB_MODE", "disabled")

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"

# LiDAR (x fwd, y left, z up) -> camera (x right, y down, z fwd), camera 0.2 m below the LiDAR
R_CAM_LIDAR = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0]], dtype=np.float64)


def forward_calib_dict(W: int = 64, H: int = 48, f: float = 40.0) -> dict:
    T = np.eye(4)
    T[:3, :3] = R_CAM_LIDAR
    T[:3, 3] = R_CAM_LIDAR @ np.array([0.0, 0.0, 0.2])  # camera origin 0.2 m below LiDAR
    return {
        "K": [[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]],
        "T_cam_lidar": T.tolist(),
        "image_size": [W, H],
        "lidar_height": 1.0,
    }


def ground_scan(rng: np.random.Generator, n: int = 400) -> np.ndarray:
    """Flat ground 1 m below the LiDAR in front of it, plus a 0.5 m box at x=6."""
    x = rng.uniform(2, 12, n)
    y = rng.uniform(-4, 4, n)
    z = np.full(n, -1.0)
    box = (np.abs(x - 6) < 0.5) & (np.abs(y) < 0.5)
    z[box] = -0.5
    return np.stack([x, y, z, rng.uniform(0, 1, n)], axis=1).astype(np.float32)


def write_folder_drive(root: Path, *, seqs=("s0", "s1"), n_frames: int = 5, W: int = 64, H: int = 48,
                       with_poses: bool = True, speed: float = 1.0) -> Path:
    """Write a tiny folder-format dataset: each sequence drives straight along world x."""
    import cv2

    rng = np.random.default_rng(0)
    root.mkdir(parents=True, exist_ok=True)
    (root / "splits.yaml").write_text(yaml.safe_dump({"train": list(seqs[:-1]) or list(seqs), "test": [seqs[-1]]}))
    (root / "classes.yaml").write_text(yaml.safe_dump(
        {"names": {0: "void", 1: "ground", 2: "box", 3: "sky"}, "traversable": ["ground"], "ignore": ["void", "sky"]}))
    for s in seqs:
        d = root / s
        for sub in ("images", "lidar", "classes", "point_classes"):
            (d / sub).mkdir(parents=True, exist_ok=True)
        (d / "calib.yaml").write_text(yaml.safe_dump(forward_calib_dict(W, H)))
        ids = [f"{i:04d}" for i in range(n_frames)]
        stamps = np.arange(n_frames) * 0.5
        (d / "frames.txt").write_text("".join(f"{f} {t:.3f}\n" for f, t in zip(ids, stamps, strict=True)))
        if with_poses:  # a 10 Hz TUM trajectory covering the frames and 10 s beyond
            t = np.arange(0, stamps[-1] + 10.0, 0.1)
            rows = np.stack([t, speed * t, 0 * t, 0 * t + 1.0, 0 * t, 0 * t, 0 * t, 0 * t + 1], 1)
            np.savetxt(d / "poses.txt", rows, fmt="%.6f")
        for f in ids:
            img = np.zeros((H, W, 3), np.uint8)
            img[: H // 2] = (120, 170, 230)
            img[H // 2 :] = (110, 90, 60)
            cv2.imwrite(str(d / "images" / f"{f}.png"), img[..., ::-1])
            cls = np.where(np.arange(H)[:, None] < H // 2, 3, 1).repeat(W, 1).astype(np.uint8)
            cv2.imwrite(str(d / "classes" / f"{f}.png"), cls)
            pts = ground_scan(rng)
            pts.astype("<f4").tofile(d / "lidar" / f"{f}.bin")
            lab = np.where(pts[:, 2] > -0.9, 2, 1).astype("<u4")
            lab.tofile(d / "point_classes" / f"{f}.label")
    return root


def pytest_sessionfinish(session, exitstatus):
    """Under the mutation run (``TRAV_MUTATION_CLEAN_TMP=1``, set by ``bench/mutation.py``):
    remove this session's ``tmp_path`` root when it ends. mutmut runs one pytest session per
    mutant, some of them writing hundreds of MB of test drives, and pytest's own cleanup (it
    keeps the last three roots) did not keep up with mutmut's children: the disk filled twice."""
    if os.environ.get("TRAV_MUTATION_CLEAN_TMP") == "1":
        factory = getattr(session.config, "_tmp_path_factory", None)
        if factory is not None and factory._basetemp is not None:
            shutil.rmtree(factory._basetemp, ignore_errors=True)


@pytest.fixture
def folder_drive(tmp_path: Path) -> Path:
    return write_folder_drive(tmp_path / "drive")


@pytest.fixture
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.skip("../shared is absent (a user's clone has none)")
    return SHARED
