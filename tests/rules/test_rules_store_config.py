"""Where the label store of a configuration lives and what it records there
(:meth:`~trav.labelers.store.LabelStore.for_config`): ``<dataset>-<labeler>-<hash>`` under the
labels folder, the hash over the dataset, the labeler and its backends, and a ``config.json``
a person can read. The name is pinned: changing how it is made would orphan every label a
user has already computed."""

from __future__ import annotations

import json
from pathlib import Path

from trav.labelers.base import LabelResult
from trav.labelers.store import LabelStore

DS = {"name": "rellis", "root": "data/rellis"}
LAB = {"name": "ours", "tau": 80}
EXTRA = {"segmenter": "sam_vit_h"}


def test_the_store_of_a_config_has_a_stable_name(tmp_path):
    store = LabelStore.for_config(tmp_path, DS, LAB, EXTRA)
    assert store.root == tmp_path / "rellis-ours-646e02792ca5"


def test_every_part_of_the_config_changes_the_store(tmp_path):
    base = LabelStore.for_config(tmp_path, DS, LAB, EXTRA).root
    assert LabelStore.for_config(tmp_path, {**DS, "root": "x"}, LAB, EXTRA).root != base
    assert LabelStore.for_config(tmp_path, DS, {**LAB, "tau": 70}, EXTRA).root != base
    assert LabelStore.for_config(tmp_path, DS, LAB, {"segmenter": "sam_vit_b"}).root != base
    # no backends and empty backends are the same configuration
    assert LabelStore.for_config(tmp_path, DS, LAB).root == LabelStore.for_config(tmp_path, DS, LAB, {}).root


def test_configs_without_names_get_generic_ones(tmp_path):
    store = LabelStore.for_config(tmp_path, {"root": "d"}, {"tau": 80})
    assert store.root.name.startswith("dataset-labeler-") and len(store.root.name) == len("dataset-labeler-") + 12


def test_config_json_records_the_config_once_readably(tmp_path):
    """Written on the first use, indented, with non-JSON values (a path) as text; a later use
    of the same store leaves it as it is."""
    extra = {**EXTRA, "weights": Path("/models/sam.pth")}
    store = LabelStore.for_config(tmp_path, DS, LAB, extra)
    f = store.root / "config.json"
    want = {"dataset": DS, "labeler": LAB, "segmenter": "sam_vit_h", "weights": "/models/sam.pth"}
    assert json.loads(f.read_text()) == want
    assert f.read_text() == json.dumps(want, indent=2)
    f.write_text("kept")
    LabelStore.for_config(tmp_path, DS, LAB, extra)
    assert f.read_text() == "kept"


def test_saving_a_label_removes_the_frames_skip_record(tmp_path):
    import numpy as np

    store = LabelStore(tmp_path)
    store.skip("a", "no pose")
    store.skip("b", "no pose")
    store.save("a", LabelResult(np.ones((2, 2), np.uint8)))
    assert store.skipped() == {"b": "no pose"}
    assert store.status("a") == "ok"
