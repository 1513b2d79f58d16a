"""experiments.tune_labeler: the procedure, and its refusal to tune on a reported world."""

from __future__ import annotations

import pytest

from experiments.tune_labeler import main, parse_grid, tune
from trav.errors import ConfigError


def _fake_run(calls):
    def run(cfg, out):
        calls.append((int(cfg.dataset.seed), float(cfg.labeler.sim_margin), list(cfg.stages)))
        # a made-up response: best at margin 0.8 on both dev worlds
        return {"label/iou": 0.9 - abs(float(cfg.labeler.sim_margin) - 0.8) + 0.001 * int(cfg.dataset.seed)}
    return run


def test_the_tuner_never_runs_on_a_reported_world(tmp_path):
    calls = []
    with pytest.raises(ConfigError, match=r"--dev-seeds 0: world seeds below table.dev_world_seeds=100"):
        tune(["labeler=ours"], parse_grid(["labeler.sim_margin=0.8,0.9"]), [100, 0], tmp_path, _fake_run(calls))
    with pytest.raises(ConfigError, match="dataset=folder: the tuner runs on generated worlds only"):
        tune(["labeler=ours", "dataset=folder", "dataset.root=/x"], [], [100], tmp_path, _fake_run(calls))
    assert calls == []  # refused before anything was labelled
    assert main(["labeler=ours", "--grid", "labeler.sim_margin=0.9", "--dev-seeds", "1", "--out", str(tmp_path)]) == 1


def test_the_tuner_picks_the_best_mean_over_dev_worlds(tmp_path):
    calls = []
    r = tune(["labeler=ours"], parse_grid(["labeler.sim_margin=0.9,0.8,1.0"]), [100, 101], tmp_path, _fake_run(calls))
    assert {c[0] for c in calls} == {100, 101} and all(c[2] == ["label"] for c in calls) and len(calls) == 6
    assert r["best"]["setting"] == ["labeler.sim_margin=0.8"]
    assert (tmp_path / "tune.json").is_file()
    with pytest.raises(ConfigError, match="expected key=v1,v2"):
        parse_grid(["labeler.sim_margin"])


def test_the_tuner_runs_every_kind_with_every_seed(tmp_path):
    seen = []

    def run(cfg, out):
        seen.append((str(cfg.dataset.kind), int(cfg.dataset.seed)))
        # urban prefers 0.8, off-road 1.0: the mean over both kinds decides (0.9 ties neither)
        best = 0.8 if cfg.dataset.kind == "urban" else 1.0
        return {"label/iou": 0.9 - 2 * abs(float(cfg.labeler.sim_margin) - best) * (1.5 if cfg.dataset.kind == "urban" else 1)}
    r = tune(["labeler=ours"], parse_grid(["labeler.sim_margin=1.0,0.8"]), [100, 101], tmp_path, run,
             kinds=["offroad", "urban"])
    assert sorted(set(seen)) == [("offroad", 100), ("offroad", 101), ("urban", 100), ("urban", 101)]
    assert len(seen) == 8
    assert r["best"]["setting"] == ["labeler.sim_margin=0.8"]  # urban's loss at 1.0 is the larger
    assert r["dev_worlds"] == ["offroad:100", "offroad:101", "urban:100", "urban:101"]
