"""Silent wrong inputs become clear errors naming the file (issue 11, item 9)."""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from trav.data import Calib, Trajectory
from trav.datasets.folder import FolderDataset
from trav.io import DataError, read_image


def _seq(root: Path, **kw):
    return FolderDataset(root=str(root), sequences=["s0"], **kw).sequences()[0]


@pytest.mark.parametrize("ext", [".jpg", ".png"])
def test_truncated_image_is_an_error(tmp_path: Path, ext: str):
    img = np.random.default_rng(0).integers(0, 255, (120, 160, 3), np.uint8)
    p = tmp_path / f"a{ext}"
    cv2.imwrite(str(p), img)
    assert read_image(p).shape == (120, 160, 3)
    p.write_bytes(p.read_bytes()[: p.stat().st_size * 2 // 3])
    with pytest.raises(DataError, match=rf"a\{ext}.*truncated"):
        read_image(p)


def test_jpeg_with_trailing_padding_still_reads(tmp_path: Path):
    p = tmp_path / "a.jpg"
    cv2.imwrite(str(p), np.full((20, 30, 3), 90, np.uint8))
    p.write_bytes(p.read_bytes() + b"\x00\x00\n")  # some cameras pad after the EOI marker
    assert read_image(p).shape == (20, 30, 3)


@pytest.mark.parametrize("sub", ["gt", "classes"])
def test_label_image_of_another_size_is_an_error(folder_drive: Path, sub: str):
    (folder_drive / "s0" / "gt").mkdir(exist_ok=True)
    cv2.imwrite(str(folder_drive / "s0" / sub / "0002.png"), np.ones((24, 32), np.uint8))
    seq = _seq(folder_drive)
    seq[1]  # the others still load
    with pytest.raises(DataError, match=rf"{sub}/0002\.png.*32x24.*64x48"):
        seq[2]


def test_gt_value_outside_0_1_255_is_an_error(folder_drive: Path):
    (folder_drive / "s0" / "gt").mkdir()
    gt = np.ones((48, 64), np.uint16)
    gt[0, 0] = 257  # a 16-bit GT: today 257 & 0xff == 1 silently
    cv2.imwrite(str(folder_drive / "s0" / "gt" / "0001.png"), gt)
    with pytest.raises(DataError, match=r"gt/0001\.png.*257"):
        _seq(folder_drive)[1]


def _edit_calib(root: Path, **changes):
    p = root / "s0" / "calib.yaml"
    data = yaml.safe_load(p.read_text())
    data.update(changes)
    p.write_text(yaml.safe_dump(data))


@pytest.mark.parametrize("kind", ["scale", "reflection"])
def test_non_rotation_extrinsic_is_an_error(folder_drive: Path, kind: str):
    T = np.array(yaml.safe_load((folder_drive / "s0" / "calib.yaml").read_text())["T_cam_lidar"])
    T[:3, :3] = T[:3, :3] * 1.1 if kind == "scale" else T[:3, :3] @ np.diag([1.0, -1.0, 1.0])
    _edit_calib(folder_drive, T_cam_lidar=T.tolist())
    with pytest.raises(DataError, match=r"calib\.yaml.*T_cam_lidar.*not a rotation"):
        _seq(folder_drive)


@pytest.mark.parametrize("fx,fy", [(0.0, 40.0), (40.0, -40.0)])
def test_non_positive_focal_length_is_an_error(folder_drive: Path, fx: float, fy: float):
    _edit_calib(folder_drive, K=[[fx, 0, 32], [0, fy, 24], [0, 0, 1]])
    with pytest.raises(DataError, match=r"calib\.yaml.*fx, fy"):
        _seq(folder_drive)


def test_non_rotation_pose_is_an_error_naming_poses_file(folder_drive: Path):
    p = folder_drive / "s0" / "poses.txt"
    rows = np.tile(np.eye(4)[:3].ravel(), (5, 1))
    rows[:, 3] = np.arange(5) * 0.5
    rows[2, :3] *= 2.0  # a scaled rotation in a 12-column file
    np.savetxt(p, rows, fmt="%.6f")
    with pytest.raises(DataError, match=r"poses\.txt.*pose 2.*not a rotation"):
        _seq(folder_drive)
    with pytest.raises(ValueError, match="pose 2"):
        Trajectory(np.arange(5.0), np.stack([np.eye(4)] * 2 + [np.diag([2.0, 1, 1, 1])] + [np.eye(4)] * 2))


@pytest.mark.parametrize("stamps", [[0, 0.5, 0.5, 1.5, 2.0], [0, 0.5, 1.0, 0.9, 2.0]])
def test_duplicate_or_decreasing_timestamps_are_an_error(folder_drive: Path, stamps):
    (folder_drive / "s0" / "frames.txt").write_text("".join(f"{i:04d} {t}\n" for i, t in enumerate(stamps)))
    with pytest.raises(DataError, match=r"frames\.txt.*strictly increasing; frame 000[23]"):
        _seq(folder_drive)


def test_pose_gap_over_the_limit_gives_no_pose(folder_drive: Path, caplog):
    p = folder_drive / "s0" / "poses.txt"
    rows = np.loadtxt(p)
    np.savetxt(p, rows[(rows[:, 0] < 0.75) | (rows[:, 0] > 1.75)], fmt="%.6f")  # a 1 s hole
    with caplog.at_level(logging.WARNING):
        seq = _seq(folder_drive, max_pose_gap_s=0.5)
    # frames at 0, 0.5, 1.0, 1.5, 2.0 s: 1.0 and 1.5 lie in the hole
    assert seq.pose_valid.tolist() == [True, True, False, False, True]
    assert seq[2].pose is None
    assert "poses.txt" in caplog.text and "gap" in caplog.text
    assert _seq(folder_drive, max_pose_gap_s=None).pose_valid.all()  # null: interpolate across


def test_calib_rejects_bad_focal_directly():
    with pytest.raises(ValueError, match="fx, fy"):
        Calib(np.diag([0.0, 1.0, 1.0]), np.eye(4), (10, 10))
