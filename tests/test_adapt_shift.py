"""experiments.adapt_shift: the shifted-world runs it composes, and its table (no training here:
the trav runs are replaced by a stand-in that writes what the adapt stage writes)."""

from __future__ import annotations

import json

import pytest

import experiments.adapt_shift as A
from trav.datasets.synthetic.traps import lighting_regime
from trav.run import compose_config


def _split(args: list[str]) -> dict:
    cfg = compose_config([a for a in args if not a.startswith(("hydra.", "stages=", "adapt.checkpoint="))])
    return {k: list(v) for k, v in cfg.dataset.split.items()}


def test_hard_light_drives_evening_and_overcast_after_a_midday_start():
    src, target = A.SHIFTS["hard-light"]
    cfg = compose_config(target + A.COMMON)
    n, t = int(cfg.dataset.num_sequences), int(cfg.dataset.test_sequences)
    regime = lambda name: lighting_regime("shift", int(name.split("_")[1]), n, t)  # noqa: E731
    src_split, drive_split = _split(src), _split(target)
    assert {regime(s) for s in src_split["train"]} == {"midday"}
    assert [regime(s) for s in drive_split["train"]] == ["evening", "overcast", "evening", "overcast"]
    assert sorted(regime(s) for s in drive_split["test"]) == ["evening", "overcast"]
    assert not set(drive_split["test"]) & set(drive_split["train"])  # held out: never driven
    assert src_split["test"] == drive_split["test"]
    # a drive of at least 2 minutes at the world's camera rate
    fps = float(cfg.dataset.rate) / int(cfg.dataset.frame_stride)
    assert len(drive_split["train"]) * A.FRAMES / fps >= 120 + len(drive_split["train"]) / fps
    assert 120.0 in [float(x) for x in cfg.adapt.report_at_s]


@pytest.mark.parametrize("shift", ["offroad-campus", "offroad-urban"])
def test_other_kinds_drive_their_train_split_and_hold_out_the_test_split(shift):
    src, target = A.SHIFTS[shift]
    cfg = compose_config(target + A.COMMON)
    assert src is None and cfg.dataset.kind == shift.split("-")[1]
    assert (cfg.adapt.split, cfg.adapt.held_out_split) == ("train", "test")
    assert int(cfg.dataset.num_sequences) - int(cfg.dataset.test_sequences) == 4


def _fake_trav(calls, gap):
    def run(args, log):
        calls.append(args)
        out = next(a.split("=", 1)[1] for a in args if a.startswith("hydra.run.dir="))
        d = A.Path(out)
        if "stages=[label,train]" in args:
            (d / "checkpoints").mkdir(parents=True)
            (d / "checkpoints" / "last.ckpt").write_text("x")
            return
        seed = int(next(a.split("=")[1] for a in args if a.startswith("dataset.seed=")))
        frozen, offline = 0.5, 0.9
        adapted = frozen + gap[seed] * (offline - frozen)
        (d / "checkpoints").mkdir(parents=True)
        if "stages=[label,train,adapt]" in args:
            (d / "checkpoints" / "last.ckpt").write_text("the ceiling")
        (d / "metrics.json").write_text(json.dumps({
            "adapt/frozen_held_out_iou": frozen, "adapt/held_out_iou": adapted, "adapt/offline_held_out_iou": offline,
            "adapt/gap_closed": gap[seed], "adapt/steps": 99.0, "adapt/seconds_driven": 123.5,
            "adapt/frozen_iou@120s": 0.4, "adapt/iou@120s": 0.6, "adapt/offline_iou@120s": 0.8}))
        (d / "adapt_curve.json").write_text(json.dumps({"held_out": {
            "curve": [[0.0, frozen, 0.0], [60.0, (frozen + adapted) / 2, 48.0], [120.0, adapted, 96.0]],
            "frozen": frozen, "offline": offline}}))
    return run


def test_runs_then_table_and_figure_and_finished_runs_are_not_rerun(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(A, "trav", _fake_trav(calls, {0: 0.25, 1: 0.5, 2: 0.75}))
    assert A.main(["hard-light", "--seeds", "0,1,2", "--out", str(tmp_path)]) == 0
    assert len(calls) == 6  # per seed: the midday start network, then the drive
    drive = [c for c in calls if "stages=[label,train,adapt]" in c]
    assert {f"adapt.checkpoint={tmp_path}/hard-light/seed{s}/source/checkpoints/last.ckpt" for s in range(3)} \
        == {a for c in drive for a in c if a.startswith("adapt.checkpoint=")}
    assert all(f"adapt.steps_per_s={A.STEPS_PER_S}" in c and f"trainer.max_epochs={A.CEILING_EPOCHS}" in c for c in drive)
    md = (tmp_path / "adapt_shift_hard-light.md").read_text()
    mean_row = next(line for line in md.splitlines() if line.startswith("| **mean**"))
    assert "0.500 ± 0.204" in mean_row  # gap closed: mean and (population) std of 0.25, 0.5, 0.75
    assert "0.700 ± 0.082" in mean_row  # the adapted held-out IoU
    assert (tmp_path / "adapt_shift_hard-light.png").stat().st_size > 5000
    calls.clear()
    assert A.main(["hard-light", "--seeds", "0,1,2", "--out", str(tmp_path)]) == 0
    assert calls == []  # everything finished: nothing runs again
    assert A.main(["hard-light", "--seeds", "0,2", "--out", str(tmp_path), "--collect"]) == 0
    assert "0.500 ± 0.250" in (tmp_path / "adapt_shift_hard-light.md").read_text()


def test_a_tagged_variant_reruns_only_the_adapt_stage_against_the_same_networks(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(A, "trav", _fake_trav(calls, {0: 0.25, 1: 0.5}))
    with pytest.raises(SystemExit, match="without a tag first"):
        A.main(["offroad-campus", "--seeds", "0", "--out", str(tmp_path), "--source", "/src.ckpt", "--tag", "x4"])
    assert A.main(["offroad-campus", "--seeds", "0,1", "--out", str(tmp_path), "--source", "/src.ckpt"]) == 0
    calls.clear()
    assert A.main(["offroad-campus", "--seeds", "0,1", "--out", str(tmp_path), "--source", "/src.ckpt",
                   "--tag", "x4", "adapt.steps_per_s=3.2"]) == 0
    assert [c[0] for c in calls] == ["stages=[adapt]"] * 2
    for s, c in enumerate(calls):
        assert "adapt.checkpoint=/src.ckpt" in c and "adapt.steps_per_s=3.2" in c
        assert f"adapt.offline_checkpoint={tmp_path}/offroad-campus/seed{s}/adapt/checkpoints/last.ckpt" in c
        # the override comes after the defaults, so it wins
        assert c.index("adapt.steps_per_s=3.2") > c.index(f"adapt.steps_per_s={A.STEPS_PER_S}")
    assert "offroad-campus+x4 (adapt.steps_per_s=3.2)" in (tmp_path / "adapt_shift_offroad-campus+x4.md").read_text()


def test_all_collects_every_shift_into_one_figure(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(A, "trav", _fake_trav(calls, {0: 0.25, 1: 0.5}))
    with pytest.raises(SystemExit, match="only with --collect"):
        A.main(["all", "--out", str(tmp_path)])
    for shift in A.SHIFTS:
        assert A.main([shift, "--seeds", "0,1", "--out", str(tmp_path), "--source", "/src.ckpt"]) == 0
    fig = tmp_path / "three.png"
    assert A.main(["all", "--collect", "--seeds", "0,1", "--out", str(tmp_path), "--figure", str(fig)]) == 0
    import matplotlib.image

    assert matplotlib.image.imread(fig).shape[1] > 2.5 * matplotlib.image.imread(
        tmp_path / "adapt_shift_offroad-urban.png").shape[1]  # three panels side by side
