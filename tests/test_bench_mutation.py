"""bench/mutation.py's own logic: the first pass's rewrite of [tool.mutmut] and its merge of
kills into mutmut's records (the mutation run itself takes hours and is not run here)."""

from __future__ import annotations

from pathlib import Path

import pytest
import tomllib

from bench.mutation import _set_toml_array, merge_first_pass, seed_from_first_pass

PYPROJECT = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()


def test_set_toml_array_replaces_a_multiline_array_with_comments_and_keeps_the_rest():
    text = _set_toml_array(PYPROJECT, "pytest_add_cli_args_test_selection", ["tests/test_mapping.py"])
    text = _set_toml_array(text, "only_mutate", ["trav/deploy/mapping.py"])
    new, old = tomllib.loads(text), tomllib.loads(PYPROJECT)
    assert new["tool"]["mutmut"]["pytest_add_cli_args_test_selection"] == ["tests/test_mapping.py"]
    assert new["tool"]["mutmut"]["only_mutate"] == ["trav/deploy/mapping.py"]
    for key in ("pytest_add_cli_args_test_selection", "only_mutate"):
        old["tool"]["mutmut"].pop(key), new["tool"]["mutmut"].pop(key)
    assert new == old


def test_set_toml_array_skips_brackets_in_strings_and_comments():
    text = 'a = ["x]", # a ] here\n  "y[" ]\nb = [1]\n'
    assert tomllib.loads(_set_toml_array(text, "a", ["z"])) == {"a": ["z"], "b": [1]}
    with pytest.raises(SystemExit, match="no `c = \\[` line"):
        _set_toml_array(text, "c", [])


def _meta(codes: dict, hashes: dict) -> dict:
    return {"exit_code_by_key": dict(codes), "hash_by_function_name": dict(hashes)}


def test_merge_takes_only_real_kills_of_unchecked_mutants_in_unchanged_functions():
    k = "trav.io.x_f__mutmut_"
    main = _meta({k + "1": None, k + "2": None, k + "3": None, k + "4": 0, k + "5": None,
                  "trav.io.x_g__mutmut_1": None}, {"x_f": "aa", "x_g": "bb"})
    first = _meta({k + "1": 1, k + "2": 0, k + "3": 36, k + "4": 1, k + "5": 3,
                   "trav.io.x_g__mutmut_1": 1, "trav.io.x_h__mutmut_1": 1}, {"x_f": "aa", "x_g": "CHANGED"})
    assert merge_first_pass(main, first) == [k + "1"]
    assert main["exit_code_by_key"] == {k + "1": 1, k + "2": None, k + "3": None, k + "4": 0,
                                        k + "5": None, "trav.io.x_g__mutmut_1": None}


def test_merge_reads_a_method_s_mangled_name():
    k = "trav.deploy.mapping.xǁTraversabilityMapǁ_move_to__mutmut_7"
    main = _meta({k: None}, {"xǁTraversabilityMapǁ_move_to": "h"})
    assert merge_first_pass(main, _meta({k: 1}, {"xǁTraversabilityMapǁ_move_to": "h"})) == [k]


def test_a_fresh_machine_s_record_is_seeded_from_the_first_pass_with_only_its_kills():
    """mutants/ is not in git: on a new machine the first pass's kills must still reach the
    full run, through a record mutmut keeps (same hashes, its other verdicts unchecked)."""
    k = "trav.io.x_f__mutmut_"
    first = _meta({k + "1": 1, k + "2": 0, k + "3": -24, k + "4": None}, {"x_f": "h"})
    first["durations_by_key"] = {k + "1": 0.5}
    main = seed_from_first_pass(first)
    assert main["exit_code_by_key"] == dict.fromkeys(first["exit_code_by_key"])
    assert merge_first_pass(main, first) == [k + "1"]
    assert main["exit_code_by_key"] == {k + "1": 1, k + "2": None, k + "3": None, k + "4": None}
    assert main["hash_by_function_name"] == {"x_f": "h"} and main["durations_by_key"] == {}
    assert first["exit_code_by_key"][k + "2"] == 0   # the first pass's record is not changed
