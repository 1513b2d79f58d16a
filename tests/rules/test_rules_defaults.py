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

CONF = Path(__file__).resolve().parents[2] / "conf"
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


# the scoring functions' keyword defaults are the RELLIS-3D / conf values too (a caller of the
# function alone gets the labeler's numbers); function argument -> conf key of the labeler
ALIASES = {"cell": "step_cell", "neighbourhood": "step_neighbourhood", "std": "camera_std",
           "quantile": "sim_quantile", "margin": "sim_margin"}


def _function_cases():
    from trav.geometry.terrain import geometric_score, step_slope
    from trav.labelers.geometric import ours_point_scores, ralcf_point_scores
    from trav.labelers.similarity import ralcf_camera_score, similarity_mask

    return [("ours", ours_point_scores), ("ours", geometric_score), ("ours", step_slope),
            ("ours", similarity_mask), ("ralcf", ralcf_point_scores), ("ralcf", ralcf_camera_score)]


@pytest.mark.parametrize("i", range(6))
def test_scoring_function_defaults_equal_the_labelers_conf(i):
    labeler, fn = _function_cases()[i]
    cfg = yaml.safe_load((CONF / "labeler" / f"{labeler}.yaml").read_text())
    checked = 0
    for name, p in inspect.signature(fn).parameters.items():
        key = ALIASES.get(name, name)
        if p.default is inspect.Parameter.empty or key not in cfg:
            continue
        assert p.default == _literal(cfg[key]), f"{fn.__name__}({name}={p.default!r}) != {labeler}.yaml {key}"
        checked += 1
    assert checked >= 1, fn.__name__
