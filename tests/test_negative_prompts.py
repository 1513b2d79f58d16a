"""experiments.negative_prompts: refuses what is not a run of labeler=ours, in one line."""

from __future__ import annotations

import pytest

from experiments.negative_prompts import analyse, main


def test_not_a_run_dir_is_one_line(tmp_path, capsys):
    assert main([str(tmp_path)]) == 1
    assert capsys.readouterr().err.startswith(f"trav: error: {tmp_path}: no config.yaml")


def test_another_labeler_is_refused(tmp_path):
    (tmp_path / "config.yaml").write_text("labeler:\n  name: ralcf\n")
    with pytest.raises(SystemExit, match="labeler=ralcf: only ours has negative prompts"):
        analyse(tmp_path)
