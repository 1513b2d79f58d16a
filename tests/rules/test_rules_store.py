"""The label store's skip record, a text file a person reads (``skipped/<key>.txt``): the
reason on one line, then ``inputs: <fingerprint>`` only when a fingerprint is given; and how
:meth:`~trav.labelers.store.LabelStore.status` reads it back."""

from __future__ import annotations

from trav.labelers.store import LabelStore


def test_a_skip_record_without_a_fingerprint_is_the_reason_alone(tmp_path):
    store = LabelStore(tmp_path)
    store.skip("a", "no   future\nmotion")
    assert store.skip_path("a").read_text() == "no future motion\n"
    assert store.status("a") == "skipped"
    assert store.status("a", "abc") is None  # not known to come from these inputs
    assert store.skipped() == {"a": "no future motion"}


def test_a_skip_record_with_a_fingerprint_names_it_and_status_checks_it(tmp_path):
    store = LabelStore(tmp_path)
    store.skip("b", "footprint not in view", fingerprint="f00d")
    assert store.skip_path("b").read_text() == "footprint not in view\ninputs: f00d\n"
    assert store.status("b", "f00d") == "skipped"
    assert store.status("b", "beef") is None
    assert store.status("b") == "skipped"


def test_an_empty_skip_record_reads_as_an_empty_reason(tmp_path):
    """A record cut short (an empty file, e.g. a full disk) is still a skip, with no reason."""
    store = LabelStore(tmp_path)
    store.skip_path("c").write_text("")
    assert store.skipped() == {"c": ""}
    assert store.status("c") == "skipped"


def test_debug_maps_up_to_the_size_limit_are_kept(tmp_path):
    """``MAX_DEBUG_ELEMENTS`` is the largest debug array stored, not the first one left out."""
    import numpy as np

    from trav.labelers.base import LabelResult
    from trav.labelers.store import MAX_DEBUG_ELEMENTS

    store = LabelStore(tmp_path)
    debug = {"at": np.zeros(MAX_DEBUG_ELEMENTS, np.uint8), "over": np.zeros(MAX_DEBUG_ELEMENTS + 1, np.uint8)}
    store.save("d", LabelResult(np.ones((2, 2), np.uint8), debug=debug))
    assert sorted(store.load("d").debug) == ["at"]


def test_a_corrupt_label_names_the_file_and_the_fix(tmp_path):
    import pytest

    from trav.io import DataError

    store = LabelStore(tmp_path)
    store.frame_path("e").write_bytes(b"not a zip")
    with pytest.raises(DataError, match=r"e\.npz: corrupt label file .*; rerun stages=\[label\] to relabel it$"):
        store.load("e")


def test_the_manifest_is_indented_for_a_person(tmp_path):
    import json

    store = LabelStore(tmp_path)
    store.skip("a", "no pose")
    m = store.write_manifest()
    text = (tmp_path / "manifest.json").read_text()
    assert json.loads(text) == m
    assert text == json.dumps(m, indent=2)
    assert text.splitlines()[1] == '  "labelled": 0,'
