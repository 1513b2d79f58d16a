"""experiments.tables: sweep dirs -> the paper's markdown tables; the table config group."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from experiments.tables import (
    NoRunsError,
    collect,
    estimation_table,
    labeling_table,
    main,
    write_tables,
)
from tests.synthetic_tiny import TINY_OVERRIDES
from trav.run import CONF_DIR

REPO = Path(__file__).resolve().parents[1]
OURS = {"name": "ours", "refined_prompts": True, "retrieval": "lowest_negative_activation"}


def fake_run(d: Path, *, labeler=None, model="dual_stream", loss="refined", dataset="synthetic",
             metrics: dict, overrides=None, stages=("label",)) -> Path:
    """A run dir as trav.run leaves it: resolved config.yaml + flat metrics.json (+ .hydra)."""
    d.mkdir(parents=True)
    cfg = {"stages": list(stages), "seed": 0, "dataset": {"name": dataset, "kind": "offroad", "root": "/x"},
           "labeler": labeler or dict(OURS), "model": {"name": model}, "loss": {"name": loss}}
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    (d / "metrics.json").write_text(json.dumps(metrics))
    if overrides is not None:
        (d / ".hydra").mkdir()
        (d / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    return d


def lab(iou, f1, pre, rec):
    return {"label/iou": iou, "label/f1": f1, "label/precision": pre, "label/recall": rec,
            "label/frames_labelled": 3.0}


def ev(iou, fpr, fnr, ap, f1, pre, rec):
    return dict(zip([f"eval/{k}" for k in ("iou", "fpr", "fnr", "ap", "f1", "precision", "recall")],
                    (iou, fpr, fnr, ap, f1, pre, rec), strict=True))


def table_rows(md: str) -> dict[str, list[str]]:
    """{method: cells} from a markdown table whose first column is the method."""
    lines = [ln for ln in md.splitlines() if ln.startswith("| ") and "---" not in ln][1:]
    return {c[0]: c[1:] for c in ([x.strip() for x in ln.strip("|").split("|")] for ln in lines)}


def test_labeling_table_names_percent_bold_and_order(tmp_path: Path):
    fake_run(tmp_path / "2_ours", metrics=lab(0.879, 0.936, 0.927, 0.944), overrides=["labeler=ours"])
    fake_run(tmp_path / "0_evaa", labeler={"name": "evaa"}, metrics=lab(0.803, 0.891, 0.866, 0.917))
    fake_run(tmp_path / "1_ralcf", labeler={"name": "ralcf"}, metrics=lab(0.804, 0.891, 0.9264, 0.859))
    fake_run(tmp_path / "3_rp", labeler={**OURS, "refined_prompts": False}, metrics=lab(0.838, 0.912, 0.913, 0.910),
             overrides=["ablation=wo_rp"])
    fake_run(tmp_path / "4_rs", labeler={**OURS, "retrieval": "highest_score"}, metrics=lab(0.873, 0.932, 0.900, 0.968))
    rows = collect(tmp_path)
    assert len(rows) == 5 and rows[0]["overrides"] == []  # natural order: 0_evaa first
    md = labeling_table(rows)
    t = table_rows(md)
    assert list(t) == ["evaa", "ralcf", "ours", "ours w/o RP", "ours w/o RS"]  # the paper's order
    assert "Dataset: synthetic (offroad)" in md and "| Dataset |" not in md
    assert t["evaa"] == ["80.3", "89.1", "86.6", "91.7"]
    assert t["ours"] == ["**87.9**", "**93.6**", "**92.7**", "94.4"]
    assert t["ralcf"][1] == "89.1" and t["ralcf"][2] == "92.6"  # 92.64 < 92.7: not bold
    assert t["ours w/o RS"][3] == "**96.8**"


def test_estimation_table_lower_is_better_and_ablation_names(tmp_path: Path):
    st = ("label", "train", "eval")
    fake_run(tmp_path / "0", metrics={**lab(0.8, 0.9, 0.9, 0.9), **ev(0.943, 0.015, 0.034, 0.939, 0.970, 0.975, 0.965)}, stages=st)
    fake_run(tmp_path / "1", model="image_only", metrics={**lab(0.8, 0.9, 0.9, 0.9), **ev(0.919, 0.022, 0.049, 0.919, 0.958, 0.966, 0.950)}, stages=st)
    fake_run(tmp_path / "2", loss="lovasz_dense", metrics={**lab(0.8, 0.9, 0.9, 0.9), **ev(0.923, 0.012, 0.054, 0.926, 0.960, 0.974, 0.945)}, stages=st)
    fake_run(tmp_path / "3", labeler={"name": "evaa"}, metrics=ev(0.5, 0.5, 0.01, 0.5, 0.5, 0.5, 0.5), stages=("eval",))
    rows = collect(tmp_path)
    t = table_rows(estimation_table(rows))
    assert list(t) == ["ours", "ours (labels: evaa)", "w/o LiDAR branch", "w/o refined loss"]
    assert t["ours"][:3] == ["**94.3**", "1.5", "3.4"]
    assert t["w/o refined loss"][1] == "**1.2**"          # FPR: the lowest is best
    assert t["ours (labels: evaa)"][2] == "**1.0**"       # FNR too
    assert t["ours (labels: evaa)"][1] == "50.0"
    # the three network runs share one labeling row (same labeler, same numbers)
    assert list(table_rows(labeling_table(rows))) == ["ours"]
    written = write_tables(tmp_path, echo=False)
    assert set(written) == {"labeling", "estimation"}
    assert (tmp_path / "table_estimation.md").read_text().count("| w/o LiDAR branch |") == 1


def test_table_ii_baselines_are_named_like_the_paper(tmp_path: Path):
    st = ("label", "train", "eval")
    runs = [("0", {"name": "evaa"}, "image_only", "evaa"), ("1", {"name": "footprint"}, "ftfoot", "ftfoot"),
            ("2", {"name": "evaa"}, "vstrong", "vstrong"), ("3", None, "dual_stream", "refined"),
            ("4", None, "vstrong", "vstrong")]  # V-STRONG trained on our labels
    for i, (d, labeler, model, loss) in enumerate(runs):
        fake_run(tmp_path / d, labeler=labeler, model=model, loss=loss, stages=st,
                 metrics=ev(0.8 + i / 100, 0.1, 0.1, 0.8, 0.8, 0.8, 0.8))
    t = table_rows(estimation_table(collect(tmp_path)))
    assert list(t) == ["EVAA", "FtFoot", "V-STRONG", "V-STRONG (labels: ours)", "ours"]
    assert t["ours"][0] == "83.0" and t["V-STRONG (labels: ours)"][0] == "**84.0**"


def test_datasets_get_a_column_and_their_own_best(tmp_path: Path):
    fake_run(tmp_path / "a" / "0", dataset="rellis", labeler={"name": "evaa"}, metrics=lab(0.80, 0.89, 0.87, 0.92))
    fake_run(tmp_path / "a" / "1", dataset="rellis", metrics=lab(0.88, 0.94, 0.93, 0.94))
    fake_run(tmp_path / "b" / "0", dataset="kitti360", labeler={"name": "evaa"}, metrics=lab(0.85, 0.92, 0.91, 0.93))
    fake_run(tmp_path / "b" / "1", dataset="kitti360", metrics=lab(0.88, 0.94, 0.96, 0.91))
    assert main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "out")]) == 0
    md = (tmp_path / "out" / "table_labeling.md").read_text()
    lines = [ln for ln in md.splitlines() if ln.startswith("| ")]
    assert lines[0].startswith("| Dataset | Method |")
    assert lines[1].startswith("| RELLIS-3D | evaa | 80.0") and lines[2].startswith("|  | ours | **88.0**")
    assert lines[3] == "| KITTI-360 | evaa | 85.0 | 92.0 | 91.0 | **93.0** |"  # best within KITTI-360
    assert not (tmp_path / "out" / "table_estimation.md").exists()  # no eval metrics: no table


def test_same_name_different_numbers_are_told_apart(tmp_path: Path):
    fake_run(tmp_path / "0", metrics=lab(0.8, 0.9, 0.9, 0.9))
    d = fake_run(tmp_path / "1", metrics=lab(0.7, 0.8, 0.8, 0.8))
    cfg = yaml.safe_load((d / "config.yaml").read_text())
    cfg["labeler"]["tau"] = 60
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    fake_run(tmp_path / "2", metrics=lab(0.6, 0.7, 0.7, 0.7), overrides=["ablation=wo_xyz"])
    t = table_rows(labeling_table(collect(tmp_path)))
    assert set(t) == {"ours (labeler.tau=None)", "ours (labeler.tau=60)", "ours [wo_xyz]"}


def test_no_finished_runs_is_a_clear_error(tmp_path: Path):
    with pytest.raises(NoRunsError, match="no such directory"):
        collect(tmp_path / "missing")
    (tmp_path / "0_evaa" / ".hydra").mkdir(parents=True)
    (tmp_path / "1_ours").mkdir()
    (tmp_path / "1_ours" / "config.yaml").write_text("stages: [label]\n")
    with pytest.raises(NoRunsError, match=r"config.yaml but no metrics.json.*1_ours.*never got to run\(\): 0_evaa"):
        collect(tmp_path)
    assert main([str(tmp_path)]) == 2
    fake_run(tmp_path / "2", metrics={"data/frames": 3.0}, stages=("inspect",))
    with pytest.raises(NoRunsError, match="no table: no run has labeling metrics"):
        write_tables(tmp_path, echo=False)


def _hydra_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides), return_hydra_config=True)


@pytest.mark.parametrize("table,params", [
    ("labeling", {"labeler": "evaa,ralcf,ours"}),
    ("labeling_ablation", {"labeler": "ours", "ablation": "none,wo_rp,wo_rs"}),
    ("estimation", {"experiment": "evaa_net,ftfoot,vstrong,ours"}),
    ("estimation_ablation", {"labeler": "ours", "ablation": "none,wo_lidar,wo_refined_loss"}),
])
def test_table_options_are_sweeps(table: str, params: dict):
    cfg = _hydra_cfg(f"table={table}")
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN"
    assert OmegaConf.to_container(cfg.hydra.sweeper.params, resolve=True) == {**params, "seed": "range(0,1)"}
    three = _hydra_cfg(f"table={table}", "table.seeds=3")  # every row with seeds 0, 1, 2
    assert OmegaConf.to_container(three.hydra.sweeper.params, resolve=True)["seed"] == "range(0,3)"
    assert list(cfg.stages) == (["label"] if table.startswith("labeling") else ["label", "train", "eval"])
    assert cfg.hydra.callbacks.tables._target_ == "experiments.callbacks.TablesCallback"


def test_ablation_none_changes_nothing():
    def job(*o):
        c = OmegaConf.to_container(_hydra_cfg(*o))
        del c["hydra"]
        return c
    assert job("ablation=none") == job()


def _cli(args: list[str], cwd: Path, timeout: int) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    return subprocess.run([sys.executable, "-m", "trav.run", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_cfg_hydra_shows_the_table_sweep(monkeypatch, capsys):
    """python -m trav.run table=labeling --cfg hydra (in-process: the CLI's own entry point)."""
    from trav.run import main as trav_main

    monkeypatch.setattr(sys, "argv", ["trav.run", "table=labeling", "--cfg", "hydra"])
    trav_main()
    out = capsys.readouterr().out
    assert "mode: MULTIRUN" in out and "labeler: evaa,ralcf,ours" in out


def test_real_multirun_ends_with_the_table(tmp_path: Path):
    """python -m trav.run -m labeler=evaa,ours from another dir: the callback writes the table."""
    sweep = tmp_path / "sweep"
    p = _cli(["-m", "labeler=evaa,ours", "stages=[label]", *TINY_OVERRIDES, f"dataset.root={tmp_path / 'world'}",
              f"paths.labels_dir={tmp_path / 'labels'}", "label.figures=0", f"hydra.sweep.dir={sweep}",
              "hydra.sweep.subdir=${hydra:job.num}_${hydra:runtime.choices.labeler}"], tmp_path, 300)
    assert p.returncode == 0, p.stderr[-3000:]
    assert sorted(q.name for q in sweep.iterdir() if q.is_dir()) == ["0_evaa", "1_ours"]
    t = table_rows((sweep / "table_labeling.md").read_text())
    assert list(t) == ["evaa", "ours"]
    m = json.loads((sweep / "1_ours" / "metrics.json").read_text())
    assert t["ours"][0].strip("*") == f"{100 * m['label/iou']:.1f}"


def test_fast_dev_run_runs_are_left_out_with_a_note(tmp_path: Path, caplog):
    fake_run(tmp_path / "0_ours", metrics=lab(0.8, 0.9, 0.9, 0.9))
    fake_run(tmp_path / "1_smoke", labeler={"name": "evaa"}, metrics={**lab(0.1, 0.2, 0.2, 0.2), "run/fast_dev_run": 1.0})
    with caplog.at_level("WARNING", logger="experiments.tables"):
        rows = collect(tmp_path)
    assert [r["labeling_method"] for r in rows] == ["ours"]
    assert "1 trainer.fast_dev_run run(s) left out of the tables" in caplog.text and "1_smoke" in caplog.text
    only = tmp_path / "only"
    fake_run(only / "0", metrics={**lab(0.1, 0.2, 0.2, 0.2), "run/fast_dev_run": 1.0})
    with pytest.raises(NoRunsError, match=r"only 1 trainer\.fast_dev_run run\(s\), left out"):
        collect(only)


def test_a_segmenter_other_than_the_default_is_in_the_method_name():
    from experiments.runs import labeling_method

    ours = {"labeler": {"name": "ours"}}
    assert labeling_method({**ours, "segmenter": {"name": "opencv"}}) == "ours"
    assert labeling_method({**ours, "segmenter": {"name": "oracle", "noise": {"jitter_px": 0.0, "seed": 0}}}) \
        == "ours [oracle]"
    assert labeling_method({**ours, "segmenter": {"name": "oracle", "noise": {"jitter_px": 4.0, "merge": 0.0,
                                                                              "split": 0.2, "seed": 3}}}) \
        == "ours [oracle, jitter_px=4.0, split=0.2]"
    # RALCF uses no segmenter: one row whatever the segmenter setting
    assert labeling_method({"labeler": {"name": "ralcf"}, "segmenter": {"name": "oracle"}}) == "ralcf"
    assert labeling_method({"labeler": {"name": "ours", "refined_prompts": False},
                            "segmenter": {"name": "sam"}}) == "ours w/o RP [sam]"
