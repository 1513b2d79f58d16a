"""omp_wait_policy=auto: passive when other processes are busy at start, else OpenMP's own."""

from __future__ import annotations

import os

import pytest

from trav import threads


@pytest.mark.parametrize("load, policy", [(0.0, "default"), (0.49, "default"), (0.5, "passive"), (1.7, "passive"),
                                          (None, "passive")])
def test_auto_follows_the_load_at_start(monkeypatch, load, policy):
    monkeypatch.setattr(threads, "other_load", lambda seconds=0.2: load)
    assert threads.choose_wait_policy("auto") == policy
    assert threads.choose_wait_policy("passive") == "passive" and threads.choose_wait_policy("default") == "default"


def test_apply_threads_exports_what_auto_chose(monkeypatch):
    import sys

    monkeypatch.delitem(sys.modules, "torch", raising=False)  # as in a fresh `python -m trav.run`
    for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # restored after the test
        monkeypatch.setenv(k, os.environ.get(k, "1"))
    n = int(os.environ.get("OMP_NUM_THREADS", "1"))
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    monkeypatch.setattr(threads, "other_load", lambda seconds=0.2: 1.0)
    threads.apply_threads(n, "auto")
    assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"
    monkeypatch.delenv("OMP_WAIT_POLICY")
    monkeypatch.setattr(threads, "other_load", lambda seconds=0.2: 0.0)
    threads.apply_threads(n, "auto")
    assert "OMP_WAIT_POLICY" not in os.environ  # quiet: the library's own policy
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")  # the user's own choice wins
    monkeypatch.setattr(threads, "other_load", lambda seconds=0.2: pytest.fail("no probe when the user chose"))
    threads.apply_threads(n, "auto")
    assert os.environ["OMP_WAIT_POLICY"] == "ACTIVE"


def test_no_probe_once_torch_is_loaded(monkeypatch):
    import torch  # noqa: F401  (loaded: OpenMP has read its policy already)

    for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.setenv(k, os.environ.get(k, "1"))
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    monkeypatch.setattr(threads, "other_load", lambda seconds=0.2: pytest.fail("probed with torch loaded"))
    threads.apply_threads(torch.get_num_threads(), "auto")
    assert "OMP_WAIT_POLICY" not in os.environ


def test_other_load_reads_proc_stat():
    load = threads.other_load(0.05)
    if load is None:
        pytest.skip("no /proc/stat here")
    assert 0.0 <= load <= (os.cpu_count() or 1) + 1e-6
