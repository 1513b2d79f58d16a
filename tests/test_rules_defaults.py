"""A labeler or loss built from Python with its defaults is the one the command line builds:
every keyword default of a labeler / loss class equals its value in ``conf/labeler/*.yaml`` /
``conf/loss/*.yaml`` (for a per-dataset value, the ``oc.select`` fallback, i.e. the value
used when the dataset gives none)."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest
import yaml

from trav.registry import LABELERS, LOSSES

CONF = Path(__file__).resolve().parents[1] / "conf"
SELECT = re.compile(r"^\$\{oc\.select:[\w.]+,(.+)\}$")


def _literal(value):
    """The value a conf entry takes without a dataset; None for one that is not a literal."""
    if isinstance(value, str) and value.startswith("${"):
        m = SELECT.match(value)
        return yaml.safe_load(m.group(1)) if m else None
    return value


def _cases():
    for group, registry in (("labeler", LABELERS), ("loss", LOSSES)):
        for path in sorted((CONF / group).glob("*.yaml")):
            yield pytest.param(registry, path, id=f"{group}/{path.stem}")


@pytest.mark.parametrize("registry, path", list(_cases()))
def test_code_defaults_equal_the_conf(registry, path):
    cfg = yaml.safe_load(path.read_text())
    params = inspect.signature(registry.get(cfg["name"]).__init__).parameters
    checked = 0
    for key, value in cfg.items():
        want = _literal(value)
        p = params.get(key)
        if key == "name" or want is None and value is not None or p is None or p.default is inspect.Parameter.empty:
            continue
        assert p.default == want, f"{path.name}: {key} = {want!r} in conf, {p.default!r} in the code"
        checked += 1
    assert checked >= 2, f"{path.name}: no default compared"
