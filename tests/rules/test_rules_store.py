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
