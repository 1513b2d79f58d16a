"""The contracts of the map_server costmap files, the prediction PNG reader and the folder
format's calibration / ego mask files that the selected tests did not pin.

Written for the mutants mutmut left alive in ``trav/deploy/costmap.py``, ``trav/io.py`` and
``trav/datasets/folder.py`` (docs/mutation.md): each test makes its small input in
``tmp_path`` and checks exact values, exact file contents or the exact error message (which
names the file). Expected values are written out by hand.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from trav.data import Calib
from trav.datasets.folder import read_calib_yaml, read_ego_mask, write_calib_yaml
from trav.deploy.costmap import costmap_image, occupancy_values, read_costmap, write_costmap
from trav.io import DataError, read_probability_png, write_png


def _error(exc, fn, *args, **kw) -> str:
    with pytest.raises(exc) as e:
        fn(*args, **kw)
    return str(e.value)


# -- costmap_image / write_costmap / read_costmap ------------------------------------------------

# rows = world y up: row 0 is the lowest y
TRAV = np.array([[0.9, 0.5, np.nan],
                 [0.49, np.inf, 0.0],
                 [1.0, -np.inf, 0.5000001]])


def test_costmap_image_values_threshold_and_row_flip() -> None:
    img = costmap_image(TRAV, 0.5)
    assert img.dtype == np.uint8 and img.shape == (3, 3)
    # first image row = the highest y (TRAV's last row); >= threshold free (254), below
    # occupied (0), NaN / inf unknown (205)
    np.testing.assert_array_equal(img, [[254, 205, 254],
                                        [0, 205, 0],
                                        [254, 254, 205]])
    assert img.flags.c_contiguous and img.flags.owndata
    # another threshold moves the boundary
    np.testing.assert_array_equal(costmap_image(TRAV, 0.95), [[254, 205, 0],
                                                              [0, 205, 0],
                                                              [0, 0, 205]])


def test_write_costmap_files(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b"  # made with its parents
    pgm, yml = write_costmap(out, TRAV, origin=(-2, 3.5), resolution=1)
    assert pgm == out / "costmap.pgm" and yml == out / "costmap.yaml"
    assert pgm.read_bytes().startswith(b"P5")  # binary PGM
    np.testing.assert_array_equal(cv2.imread(str(pgm), cv2.IMREAD_UNCHANGED), costmap_image(TRAV, 0.5))
    text = yml.read_text()
    meta = yaml.safe_load(text)
    assert list(meta) == ["image", "mode", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"]
    assert meta == {"image": "costmap.pgm", "mode": "trinary", "resolution": 1.0, "origin": [-2.0, 3.5, 0.0],
                    "negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196}
    assert type(meta["resolution"]) is float and all(type(v) is float for v in meta["origin"])
    assert text.startswith("image: costmap.pgm\nmode: trinary\nresolution: 1.0\n")

    # again into the same folder, with a name and a threshold
    pgm2, yml2 = write_costmap(out, TRAV, origin=(0.0, 0.0), resolution=0.25, threshold=0.95, name="m")
    assert (pgm2.name, yml2.name) == ("m.pgm", "m.yaml")
    np.testing.assert_array_equal(cv2.imread(str(pgm2), cv2.IMREAD_UNCHANGED), costmap_image(TRAV, 0.95))
    assert yaml.safe_load(yml2.read_text())["image"] == "m.pgm"
    assert yaml.safe_load(yml.read_text())["image"] == "costmap.pgm"  # the first pair untouched


def test_write_costmap_thresholds_a_float32_layer_at_its_exact_value(tmp_path: Path) -> None:
    # the map's layers are float32: float32(0.7) = 0.69999998..., below map.threshold=0.7, so
    # occupied (compared in float32 it would equal 0.7 and read as free); float32(0.71) is free
    layer = np.array([[0.7, 0.71], [0.7, 0.5]], np.float32)
    pgm, _ = write_costmap(tmp_path, layer, origin=(0.0, 0.0), resolution=0.1, threshold=0.7)
    np.testing.assert_array_equal(cv2.imread(str(pgm), cv2.IMREAD_UNCHANGED), [[0, 0], [0, 254]])


def test_write_costmap_names_the_image_it_could_not_write(tmp_path: Path) -> None:
    msg = _error(OSError, write_costmap, tmp_path, TRAV, (0.0, 0.0), 0.5, name="missing/x")
    assert msg == f"{tmp_path / 'missing' / 'x.pgm'}: could not write the costmap image"


def test_read_costmap_reads_back_what_write_costmap_wrote(tmp_path: Path) -> None:
    _, yml = write_costmap(tmp_path, TRAV, origin=(1.0, 2.0), resolution=0.5)
    back = read_costmap(str(yml))
    occ = back.pop("occupancy")
    assert back == yaml.safe_load(yml.read_text())
    assert occ.dtype == np.int8
    # OccupancyGrid layout again (row 0 = lowest y): 0 free, 100 occupied, -1 unknown
    np.testing.assert_array_equal(occ, [[0, 0, -1],
                                        [100, -1, 100],
                                        [0, -1, 0]])


def test_read_costmap_trinary_thresholds_and_negate(tmp_path: Path) -> None:
    # occupancy (255 - p) / 255 for p = 255, 200, 150, 100, 50, 0: 0, .216, .412, .608, .804, 1
    img = np.array([[255, 200, 150], [100, 50, 0]], np.uint8)
    assert cv2.imwrite(str(tmp_path / "g.pgm"), img)
    meta = {"image": "g.pgm", "mode": "trinary", "resolution": 0.1, "origin": [0.0, 0.0, 0.0],
            "negate": 0, "occupied_thresh": (255.0 - 100) / 255.0, "free_thresh": (255.0 - 200) / 255.0}
    (tmp_path / "g.yaml").write_text(yaml.safe_dump(meta))
    occ = read_costmap(tmp_path / "g.yaml")["occupancy"]
    # the thresholds are strict: exactly at free_thresh / occupied_thresh is unknown
    np.testing.assert_array_equal(occ, [[-1, 100, 100], [0, -1, -1]])

    # negate: 1 reads p / 255 as the occupancy: 1, .784, .588 | .392, .196, 0
    (tmp_path / "g.yaml").write_text(yaml.safe_dump({**meta, "negate": 1, "occupied_thresh": 0.7,
                                                     "free_thresh": 0.3}))
    occ = read_costmap(tmp_path / "g.yaml")["occupancy"]
    np.testing.assert_array_equal(occ, [[-1, 0, 0], [100, 100, -1]])
    # ... by 255 exactly: at the thresholds 200 / 255 and 50 / 255 those pixels are unknown
    (tmp_path / "g.yaml").write_text(yaml.safe_dump({**meta, "negate": 1, "occupied_thresh": 200 / 255.0,
                                                     "free_thresh": 50 / 255.0}))
    occ = read_costmap(tmp_path / "g.yaml")["occupancy"]
    np.testing.assert_array_equal(occ, [[-1, -1, 0], [100, -1, -1]])


def test_read_costmap_names_the_missing_image(tmp_path: Path) -> None:
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({"image": "gone.pgm", "negate": 0,
                                                     "occupied_thresh": 0.65, "free_thresh": 0.196}))
    msg = _error(FileNotFoundError, read_costmap, tmp_path / "c.yaml")
    assert msg == f"{tmp_path / 'c.yaml'}: its image gone.pgm is missing or unreadable"


# -- occupancy_values ----------------------------------------------------------------------------


def test_occupancy_values_grades_and_clips() -> None:
    trav = np.array([[0.25, 0.745, 0.0], [1.5, -0.5, np.nan], [np.inf, 0.994, 1.0]])
    out = occupancy_values(trav)
    assert out.dtype == np.int8 and out.shape == (3, 3)
    # round(100 * (1 - t)), clipped to 0..100 (a value outside [0, 1] is not wrapped), -1 unknown
    np.testing.assert_array_equal(out, [[75, 26, 100], [0, 100, -1], [-1, 1, 0]])


def test_occupancy_values_of_a_float32_layer_round_its_exact_value() -> None:
    # the map's layers are float32; the grade is of the float32 value itself, computed in
    # float64: float32(0.015) is 0.01499999966..., 100 * (1 - t) = 98.50000003 -> 99 (in
    # float32 arithmetic it would be 98.5 -> 98); float32(0.025) = 0.0250000004 -> 97
    trav = np.array([[0.015, 0.025], [0.055, 0.5]], np.float32)
    np.testing.assert_array_equal(occupancy_values(trav), [[99, 97], [95, 50]])


# -- read_probability_png ------------------------------------------------------------------------


def test_read_probability_png_values_are_float32(tmp_path: Path) -> None:
    m = np.array([[0, 51, 255], [128, 1, 204]], np.uint8)
    assert cv2.imwrite(str(tmp_path / "p.png"), m)
    p = read_probability_png(tmp_path / "p.png")
    assert p.dtype == np.float32 and p.shape == (2, 3)
    np.testing.assert_array_equal(p, m.astype(np.float32) / np.float32(255.0))


def test_read_probability_png_names_a_missing_or_broken_file(tmp_path: Path) -> None:
    missing = tmp_path / "none.png"
    assert _error(DataError, read_probability_png, missing) == f"{missing}: prediction PNG not found"
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image at all")
    assert _error(DataError, read_probability_png, junk) == (
        f"{junk}: unreadable prediction PNG (corrupt or not an image format OpenCV reads)")


def test_read_probability_png_refusal_message_in_full(tmp_path: Path) -> None:
    p16 = tmp_path / "p16.png"
    assert cv2.imwrite(str(p16), np.full((2, 2), 60000, np.uint16))
    assert _error(DataError, read_probability_png, p16) == (
        f"{p16}: prediction PNG is single-channel uint16; expected single-channel 8-bit "
        "(probability x 255, as stages=[predict] writes it): rerun stages=[predict] or convert it")
    rgb = tmp_path / "rgb.png"
    assert cv2.imwrite(str(rgb), np.zeros((2, 2, 3), np.uint8))
    assert _error(DataError, read_probability_png, rgb).startswith(
        f"{rgb}: prediction PNG is 3-channel uint8; expected single-channel 8-bit (")


# -- folder: calib.yaml, ego_mask.png ------------------------------------------------------------


def _calib(**kw) -> Calib:
    K = np.array([[100.0, 0, 64], [0, 100.0, 48], [0, 0, 1]])
    return Calib(K=K, T_cam_lidar=np.eye(4), image_size=(128, 96), **kw)


def test_read_calib_yaml_names_a_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "calib.yaml"
    assert _error(DataError, read_calib_yaml, path) == f"{path}: calibration file not found"


def test_read_calib_yaml_names_the_file_of_a_malformed_calibration(tmp_path: Path) -> None:
    path = tmp_path / "calib.yaml"
    path.write_text("K: abc\nT_cam_lidar: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n"
                    "image_size: [8, 4]\n")
    assert _error(DataError, read_calib_yaml, path) == (
        f"{path}: malformed calibration: could not convert string to float: 'abc'")


def test_write_calib_yaml_leaves_the_default_model_out(tmp_path: Path) -> None:
    path = tmp_path / "calib.yaml"
    write_calib_yaml(path, _calib())
    text = path.read_text()
    assert list(yaml.safe_load(text)) == ["K", "T_cam_lidar", "image_size"]
    assert "plumb_bob" not in text and "distortion_model" not in text
    write_calib_yaml(path, _calib(distortion_model="equidistant"))
    assert yaml.safe_load(path.read_text())["distortion_model"] == "equidistant"


def test_write_calib_yaml_keeps_the_key_order_and_the_lidar_height(tmp_path: Path) -> None:
    path = tmp_path / "calib.yaml"
    T_bl = np.eye(4)
    T_bl[2, 3] = 0.6
    write_calib_yaml(path, _calib(dist=np.array([0.1, -0.02, 0.003, 0.0]), distortion_model="equidistant",
                                  lidar_height=np.float32(1.25), T_base_lidar=T_bl))
    text = path.read_text()
    data = yaml.safe_load(text)
    # in the order written (not sorted: sorted would put T_base_lidar second)
    assert list(data) == ["K", "T_cam_lidar", "image_size", "dist", "distortion_model", "lidar_height",
                          "T_base_lidar"]
    assert "lidar_height: 1.25\n" in text and data["lidar_height"] == 1.25
    assert data["dist"] == [0.1, -0.02, 0.003, 0.0]
    back = read_calib_yaml(path)
    assert back.lidar_height == 1.25 and back.distortion_model == "equidistant"
    np.testing.assert_array_equal(back.T_base_lidar, T_bl)


def test_the_ego_mask_error_lists_the_first_five_bad_values(tmp_path: Path) -> None:
    m = np.zeros((4, 8), np.uint8)
    m[0, :7] = [1, 2, 3, 4, 5, 6, 7]
    m[1, :] = 255
    path = tmp_path / "ego_mask.png"
    write_png(path, m)
    assert _error(DataError, read_ego_mask, path, (8, 4)) == (
        f"{path}: ego mask values must be 0 (scene) or 255 (robot body), found [1, 2, 3, 4, 5]; "
        "save it without anti-aliasing (threshold at 128)")


def test_the_ego_mask_is_true_on_255_and_its_size_is_checked(tmp_path: Path) -> None:
    m = np.zeros((4, 8), np.uint8)
    m[3, 2:6] = 255
    path = tmp_path / "ego_mask.png"
    write_png(path, m)
    ego = read_ego_mask(path, (8, 4))
    assert ego.dtype == bool and ego.shape == (4, 8)
    np.testing.assert_array_equal(np.argwhere(ego), [[3, 2], [3, 3], [3, 4], [3, 5]])
    assert _error(DataError, read_ego_mask, path, (4, 8)) == (
        f"{path}: ego mask is 8x4 but calib.yaml says image_size [4, 8]; draw it on a frame of this camera")
