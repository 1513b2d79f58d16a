"""The folder reader's frame list and what a sequence's labels depend on
(``FolderDataset.load_sequence``, ``read_numbered_table``, ``trav/datasets/folder.py``), word
for word: a missing, empty or malformed ``frames.txt``, a timestamp that does not increase
(named with the frame before it, not one further away), listed frames without an image, the
comments of a table, and the files a frame's stored label is fingerprinted on.

Each case edits one file of the tiny drive ``tests/conftest.py`` writes (frames ``0000`` to
``0004`` at 0.5 s steps), so every expected message is known in advance.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import write_folder_drive
from trav.datasets.folder import FolderDataset, read_numbered_table
from trav.errors import TravError


@pytest.fixture
def drive(tmp_path: Path) -> Path:
    return write_folder_drive(tmp_path / "drive", seqs=("s0",))


def error(root: Path) -> str:
    with pytest.raises(TravError) as e:
        FolderDataset(root=str(root)).load_sequence("s0")
    return str(e.value)


def test_a_table_keeps_what_comes_before_the_first_hash(tmp_path):
    p = tmp_path / "t.txt"
    p.write_text("a 1 # first # second\n\n   \n# only a comment\nb  2\n")
    assert read_numbered_table(p, "test table") == [(1, ["a", "1"]), (5, ["b", "2"])]
    with pytest.raises(TravError) as e:
        read_numbered_table(tmp_path / "missing.txt", "test table")
    assert str(e.value) == f"{tmp_path / 'missing.txt'}: test table not found"


def test_a_missing_frame_list_is_named(drive):
    (drive / "s0" / "frames.txt").unlink()
    assert error(drive) == f"{drive / 's0' / 'frames.txt'}: frame list not found"


def test_a_frame_list_of_only_comments_lists_no_frames(drive):
    (drive / "s0" / "frames.txt").write_text("# frame_id timestamp\n\n")
    assert error(drive) == f"{drive / 's0' / 'frames.txt'}: no frames listed"


def test_a_line_without_a_timestamp_is_refused_with_the_format(drive):
    (drive / "s0" / "frames.txt").write_text("0000 0.0\n0001\n")
    assert error(drive) == (f"{drive / 's0' / 'frames.txt'}: each line must be "
                            "'<frame_id> <timestamp_seconds>'")


def test_a_timestamp_that_goes_back_is_named_with_the_frame_before_it(drive):
    (drive / "s0" / "frames.txt").write_text("0000 0.0\n0001 0.5\n0002 1.0\n0003 0.75\n0004 2.0\n")
    assert error(drive) == (f"{drive / 's0' / 'frames.txt'}: timestamps must be strictly increasing; "
                            "frame 0003 at 0.75 s follows frame 0002 at 1.0 s (1 such frames); fix the "
                            "clock or drop the duplicate frames")


def test_listed_frames_without_an_image_are_counted_and_the_first_named(drive):
    for f in ("0001", "0003"):
        (drive / "s0" / "images" / f"{f}.png").unlink()
    assert error(drive) == f"{drive / 's0' / 'images'}: no image for 2 listed frames (first: 0001)"


def test_a_frames_label_depends_on_the_shared_files_its_image_and_its_scan(drive):
    seq = FolderDataset(root=str(drive)).load_sequence("s0")
    d = drive / "s0"
    assert seq.inputs(2) == [d / "calib.yaml", d / "frames.txt", d / "poses.txt", d / "ego_mask.png",
                             d / "images" / "0002.png", d / "lidar" / "0002.bin"]
    assert seq.loader(2).key.endswith("0002") and seq.meta["ego_mask_share"] == 0.0


def test_a_calibration_that_is_not_a_mapping_is_named_with_what_it_is(drive):
    (drive / "s0" / "calib.yaml").write_text("- 1\n- 2\n")
    assert error(drive) == f"{drive / 's0' / 'calib.yaml'}: expected a mapping at the top level, got list"


def test_a_missing_dataset_root_names_the_setting(tmp_path):
    with pytest.raises(TravError) as e:
        FolderDataset(root=str(tmp_path / "nowhere"))
    assert str(e.value) == f"{tmp_path / 'nowhere'}: dataset root not found (config key dataset.root)"


# -- the dataset's own files: splits.yaml and classes.yaml ----------------------------------------

def test_a_given_split_wins_over_splits_yaml(drive):
    write_folder_drive(drive, seqs=("s1",))  # a second sequence; splits.yaml now names s1 only
    ds = FolderDataset(root=str(drive), split={"train": ["s0"], "test": ["s0"]})
    assert ds.sequence_names("train") == ["s0"]
    assert FolderDataset(root=str(drive)).sequence_names("test") == ["s1"]


def test_the_datasets_yaml_files_are_named_when_malformed(drive):
    (drive / "splits.yaml").write_text("[s0]\n")
    assert error_init(drive) == f"{drive / 'splits.yaml'}: expected a mapping at the top level, got list"
    (drive / "splits.yaml").unlink()
    (drive / "classes.yaml").write_text("names: {0: a\n")
    assert error_init(drive).startswith(f"{drive / 'classes.yaml'}: malformed YAML (")


def error_init(root: Path, **kw) -> str:
    with pytest.raises(TravError) as e:
        FolderDataset(root=str(root), **kw)
    return str(e.value)


def test_classes_yaml_without_traversable_or_ignore_lists_has_none(drive):
    (drive / "classes.yaml").write_text("names: {0: ground, 1: rock}\n")
    ds = FolderDataset(root=str(drive))
    assert ds.class_names == {0: "ground", 1: "rock"}
    assert ds.class_map.traversable == set() and ds.class_map.ignore == set()
    # given lists win over the file's
    (drive / "classes.yaml").write_text("names: {0: ground, 1: rock}\ntraversable: [rock]\nignore: [ground]\n")
    ds = FolderDataset(root=str(drive), traversable_classes=["ground"], ignore_classes=[])
    assert ds.class_map.traversable == {"ground"} and ds.class_map.ignore == set()


def test_an_unknown_class_name_is_named_with_the_file(drive):
    (drive / "classes.yaml").write_text("names: {0: ground}\ntraversable: [grass]\n")
    assert error_init(drive) == (f"{drive / 'classes.yaml'}: class names ['grass'] are not in the "
                                 "ontology; known: ['ground']")


def test_without_classes_yaml_there_are_no_classes(drive):
    (drive / "classes.yaml").unlink()
    ds = FolderDataset(root=str(drive))
    assert ds.class_names == {} and ds.class_map is None


def test_a_sequence_carries_the_class_names_and_the_ego_masks_share(drive):
    import cv2
    import numpy as np

    mask = np.zeros((48, 64), np.uint8)
    mask[36:, :32] = 255  # the robot's body in a quarter of the image's left half: 1/8
    cv2.imwrite(str(drive / "s0" / "ego_mask.png"), mask)
    seq = FolderDataset(root=str(drive)).load_sequence("s0")
    assert seq.meta["class_names"] == {0: "void", 1: "ground", 2: "box", 3: "sky"}
    assert seq.meta["ego_mask_share"] == 0.125


def test_an_image_of_another_size_names_both_sizes(drive):
    import cv2
    import numpy as np

    img = drive / "s0" / "images" / "0001.png"
    cv2.imwrite(str(img), np.zeros((40, 60, 3), np.uint8))
    seq = FolderDataset(root=str(drive)).load_sequence("s0")
    with pytest.raises(TravError) as e:
        seq.loader(1)
    assert str(e.value) == f"{img}: image is 60x40 but calib.yaml says image_size [64, 48]"


def test_a_frame_without_class_files_has_no_labels_and_one_with_them_uint8_gt(drive):
    import shutil

    import cv2
    import numpy as np

    mask = np.zeros((48, 64), np.uint8)
    mask[40:] = 255
    cv2.imwrite(str(drive / "s0" / "ego_mask.png"), mask)
    f = FolderDataset(root=str(drive)).load_sequence("s0").loader(2)
    assert f.timestamp == 1.0 and f.gt.dtype == np.uint8 and (f.gt[40:] == 255).all()
    assert f.pixel_classes is not None and f.point_classes is not None
    for sub in ("classes", "point_classes"):
        shutil.rmtree(drive / "s0" / sub)
    f = FolderDataset(root=str(drive)).load_sequence("s0").loader(2)  # classes.yaml is still there
    assert f.gt is None and f.pixel_classes is None and f.point_classes is None
    # a GT image: kept as uint8 and the robot's body ignored
    (drive / "s0" / "gt").mkdir()
    cv2.imwrite(str(drive / "s0" / "gt" / "0002.png"), np.ones((48, 64), np.uint16))
    f = FolderDataset(root=str(drive)).load_sequence("s0").loader(2)
    assert f.gt.dtype == np.uint8 and (f.gt[:40] == 1).all() and (f.gt[40:] == 255).all()
    (drive / "s0" / "ego_mask.png").unlink()
    f = FolderDataset(root=str(drive)).load_sequence("s0").loader(2)
    assert f.gt.dtype == np.uint8 and (f.gt == 1).all()


def test_a_gt_image_of_other_values_lists_five_of_them(drive):
    import cv2
    import numpy as np

    (drive / "s0" / "gt").mkdir()
    gt = np.zeros((48, 64), np.uint8)
    gt[0, :7] = [2, 3, 4, 5, 6, 7, 8]
    p = drive / "s0" / "gt" / "0000.png"
    cv2.imwrite(str(p), gt)
    with pytest.raises(TravError) as e:
        FolderDataset(root=str(drive)).load_sequence("s0").loader(0)
    assert str(e.value) == (f"{p}: GT values must be 0 (not traversable), 1 (traversable) or 255 "
                            "(ignore); found [2, 3, 4, 5, 6]")
