"""Tables with their spread (``table.seeds=N``): mean ± std per row, the tie rule, labels
counted once, the per-class table, and the seed-free label store."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

from experiments.class_table import class_table
from experiments.spread import mark_best, mean_std
from experiments.tables import collect, estimation_table, labeling_table, write_tables
from tests.test_tables import ev, fake_run, lab, table_rows


def seeded(d: Path, seed: int, **kw) -> Path:
    run = fake_run(d, **kw)
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    cfg["seed"] = seed
    cfg["table"] = {"seeds": 3}
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    return run


def test_mean_std_is_the_sample_std():
    m, s = mean_std([0.90, 0.92, 0.94])
    assert m == pytest.approx(0.92) and s == pytest.approx(0.02)
    assert mean_std([0.5]) == (0.5, None) and mean_std([None]) == (None, None)


def test_tie_rule():
    # 96.5 +- 0.2 vs 95.0 +- 0.3: 1.5 > 0.5 -> bold; the others unmarked
    assert mark_best([96.5, 95.0, 90.0], [0.2, 0.3, 0.1], True, True) == ["bold", "", ""]
    # 96.5 +- 0.6 vs 96.0 +- 0.4: 0.5 <= 1.0 -> both tied; 94.0 is 2.5 behind (> 0.6 + 0.1)
    assert mark_best([96.0, 96.5, 94.0], [0.4, 0.6, 0.1], True, True) == ["tied", "tied", ""]
    # lower is better (FPR): 9.0 +- 0.5 beats 13.5 +- 1.0
    assert mark_best([9.0, 13.5], [0.5, 1.0], False, True) == ["bold", ""]
    # exactly the combined stds apart is a tie, not a win
    assert mark_best([10.0, 9.0], [0.5, 0.5], True, True) == ["tied", "tied"]
    # no spread (one run per row): the best shown value bold, its ties too (as before)
    assert mark_best([96.54, 96.55, 90.0], [None, None, None], True, False) == ["bold", "bold", ""]


def write_ablation_sweep(root: Path, ious: dict[str, list[float]]) -> None:
    models = {"ours": ("dual_stream", "refined"), "wo_lidar": ("image_only", "refined"),
              "wo_loss": ("dual_stream", "lovasz_dense")}
    j = 0
    for row, vals in ious.items():
        model, loss = models[row]
        for seed, iou in enumerate(vals):
            seeded(root / f"{j}_s{seed}_{row}", seed, model=model, loss=loss, stages=("label", "train", "eval"),
                   metrics={**lab(0.80, 0.89, 0.99, 0.81), **ev(iou, 0.1, 0.03, 0.99, 0.98, 0.99, 0.97),
                            "eval/class/grass": iou, "eval/class/rock": 1 - iou})
            j += 1


def test_seeds_average_into_mean_pm_std_rows(tmp_path: Path):
    write_ablation_sweep(tmp_path, {"ours": [0.960, 0.965, 0.970], "wo_lidar": [0.950, 0.966, 0.958],
                                    "wo_loss": [0.900, 0.902, 0.904]})
    rows = collect(tmp_path)
    md = estimation_table(rows)
    t = table_rows(md)
    assert list(t) == ["ours", "w/o LiDAR branch", "w/o refined loss"]  # one row per method, not per seed
    assert "| Method (n=3) |" in md and "seeds 0, 1, 2" in md
    # ours 96.5 +- 0.5 vs w/o LiDAR 95.8 +- 0.8: 0.7 <= 1.3, tied (italic), nobody bold
    assert t["ours"][0] == "*96.5 ± 0.5*" and t["w/o LiDAR branch"][0] == "*95.8 ± 0.8*"
    assert t["w/o refined loss"][0] == "90.2 ± 0.2"
    assert t["ours"][1] == "*10.0 ± 0.0*"  # identical FPRs: all tied
    # the labels are one measurement (shared store), whatever the seed: one row, no spread
    lt = labeling_table(rows)
    assert table_rows(lt) == {"ours": ["80.0", "89.0", "99.0", "81.0"]} and "identical numbers count once" in lt


def test_a_clear_win_is_bold(tmp_path: Path):
    write_ablation_sweep(tmp_path, {"ours": [0.970, 0.972, 0.974], "wo_lidar": [0.950, 0.952, 0.954]})
    t = table_rows(estimation_table(collect(tmp_path)))
    assert t["ours"][0] == "**97.2 ± 0.2**" and t["w/o LiDAR branch"][0] == "95.2 ± 0.2"


def test_per_class_table_averages_seeds(tmp_path: Path):
    write_ablation_sweep(tmp_path, {"ours": [0.970, 0.972, 0.974], "wo_lidar": [0.950, 0.952, 0.954]})
    (tmp_path / "0_s0_ours" / "eval_classes.md").write_text(
        "| class | GT | pixels | % predicted traversable |\n|---|---|---:|---:|\n"
        "| grass | traversable | 100 | 97.0 |\n| rock | not | 10 | 3.0 |\n")
    md = class_table(collect(tmp_path))
    t = table_rows(md)
    assert list(t) == ["grass", "rock"]
    assert t["grass"] == ["traversable", "**97.2 ± 0.2**", "95.2 ± 0.2"]
    assert t["rock"] == ["not", "**2.8 ± 0.2**", "4.8 ± 0.2"]  # lower is better for obstacles
    assert "ours (n=3)" in md
    written = write_tables(tmp_path, echo=False)
    assert set(written) == {"labeling", "estimation", "classes"}


def test_other_config_differences_still_make_separate_rows(tmp_path: Path):
    for seed in (0, 1):
        seeded(tmp_path / f"a{seed}", seed, metrics=lab(0.80 + 0.01 * seed, 0.9, 0.9, 0.9))
        d = seeded(tmp_path / f"b{seed}", seed, metrics=lab(0.70 + 0.01 * seed, 0.8, 0.8, 0.8))
        cfg = yaml.safe_load((d / "config.yaml").read_text())
        cfg["labeler"]["tau"] = 60
        (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    t = table_rows(labeling_table(collect(tmp_path)))
    assert set(t) == {"ours (labeler.tau=None)", "ours (labeler.tau=60)"}
    assert t["ours (labeler.tau=60)"][0] == "70.5 ± 0.7"


def test_label_store_key_holds_no_seed(tmp_path: Path):
    """The seed drives network init and data order only: every seed's run shares one store."""
    from tests.test_tables import _hydra_cfg
    from trav.stages.context import RunContext
    from trav.stages.label import label_store

    roots = set()
    for seed in (0, 1, 2):
        cfg = _hydra_cfg(f"seed={seed}", f"paths.labels_dir={tmp_path}")
        cfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
        del cfg["hydra"]
        roots.add(str(label_store(RunContext(cfg=cfg, out_dir=tmp_path / str(seed))).root))
    assert len(roots) == 1


def test_hard_world_is_named_with_its_kind():
    from experiments.tables import dataset_name

    assert dataset_name({"dataset": {"name": "synthetic_hard", "kind": "urban"}}) == "synthetic_hard (urban)"


def test_settings_of_a_stage_the_run_did_not_run_do_not_split_a_row():
    from experiments.spread import group_rows

    def run(seed, iou, **extra):
        cfg = {"seed": seed, "stages": ["label"], "labeler": {"name": "ours"}, **extra}
        return {"dir": f"r{seed}", "config": cfg, "metrics": {"label/iou": iou}}
    # a sweep that spanned a trav update: the later runs' config has map and node settings
    runs = [run(0, 0.8), run(1, 0.82, map={"grid": {"step": "window"}}, ros={"adapt": False}),
            run(2, 0.84, map={"grid": {"step": "window"}}, ros={"adapt": False})]
    rows = group_rows("synthetic (offroad)", "ours", runs, ["label/iou"], "label/")
    assert [(r.name, r.n) for r in rows] == [("ours", 3)]
    assert abs(rows[0].mean["iou"] - 0.82) < 1e-12
    # ... but a run that did run the map stage is another variant for a map setting
    runs = [run(0, 0.8, stages=["label", "map"], map={"grid": {"step": "cell"}}),
            run(1, 0.82, stages=["label", "map"], map={"grid": {"step": "window"}})]
    names = sorted(r.name for r in group_rows("d", "ours", runs, ["label/iou"], "label/"))
    assert names == ["ours (map.grid.step=cell)", "ours (map.grid.step=window)"]
    # a labeler setting always splits
    runs = [run(0, 0.8, labeler={"name": "ours", "sim_margin": 0.6}),
            run(1, 0.7, labeler={"name": "ours", "sim_margin": 0.9})]
    assert len(group_rows("d", "ours", runs, ["label/iou"], "label/")) == 2
