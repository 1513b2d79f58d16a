"""label -> train -> eval end to end on a tiny synthetic world, and the network ablations."""

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from tests.synthetic_tiny import TINY_OVERRIDES
from trav.errors import DataError
from trav.run import CONF_DIR, run

FAST = [*TINY_OVERRIDES, "train.image_size=[96,64]", "train.batch_size=2", "label.figures=1",
        "eval.figures=1", "logger=csv",
        "trainer.log_every_n_steps=1"]


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("world")


def _cfg(world: Path, tmp: Path, *overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=[
            *FAST, f"dataset.root={world}", f"paths.labels_dir={tmp / 'labels'}", *overrides])


def test_label_train_eval(world: Path, tmp_path: Path):
    out = tmp_path / "run"
    # 6 epochs (2 steps each): after 1 the network's AP is within 0.002 of a constant's
    m = run(_cfg(world, tmp_path, "trainer.max_epochs=6", "train.pretrain_lidar.epochs=1"), out)
    for k in ("label/iou", "label/f1", "eval/iou", "eval/fpr", "eval/fnr", "eval/ap",
              "eval/f1", "eval/precision", "eval/recall"):
        assert k in m and 0.0 <= m[k] <= 1.0, k
    assert np.isfinite(m["train/loss"]) and m["train/loss"] > 0
    assert m["label/frames_labelled"] == 3 and m["train/frames"] == 3 and m["eval/frames"] == 3
    assert (out / "checkpoints" / "last.ckpt").is_file()
    assert "| dual_stream+refined |" in (out / "eval_table.md").read_text()
    # per class at the same threshold: the traversable classes' pixel-weighted share is the
    # recall, the other classes' the FPR (GT here is made from the class images)
    assert "| class | GT | pixels |" in (out / "eval_classes.md").read_text()
    rows = [r.split("|")[1:-1] for r in (out / "eval_classes.md").read_text().splitlines()
            if r.startswith("| ") and not r.startswith("| class")]
    for gt_kind, key in (("traversable", "eval/recall"), ("not", "eval/fpr")):
        px = np.array([int(r[2]) for r in rows if r[1].strip() == gt_kind])
        share = np.array([float(r[3]) / 100 for r in rows if r[1].strip() == gt_kind])
        assert (px * share).sum() / px.sum() == pytest.approx(m[key], abs=2e-3), key
    # The method beats its parts, by margins chosen from values measured on this world
    # (2026-12-15, seeds 0/1/2; the labels do not depend on the seed):
    #   label IoU: ours 0.754, the footprint alone 0.343
    #   eval AP after 6 epochs: 0.944 / 0.934 / 0.972; a constant predictor's AP is the share of
    #   traversable GT pixels, 0.8995 (after 1 epoch: 0.902 / 0.916 / 0.953, too close to call)
    foot = run(_cfg(world, tmp_path, "labeler=footprint", "stages=[label]", "label.figures=0"), tmp_path / "fp")
    assert m["label/iou"] > foot["label/iou"] + 0.25
    px = np.array([int(r[2]) for r in rows])
    base_rate = px[[r[1].strip() == "traversable" for r in rows]].sum() / px.sum()
    assert m["eval/ap"] > base_rate + 0.015
    figs = {p.name.split("_")[0] for p in (out / "figures").glob("*.png")}
    assert figs == {"label", "eval"}
    # one named log folder per training phase, not Lightning's version_0 / version_1
    assert sorted(p.parent.name for p in (out / "logs").rglob("metrics.csv")) == ["pretrain_lidar", "train"]
    # eval alone from the saved checkpoint gives the same numbers
    again = run(_cfg(world, tmp_path, "stages=[eval]", f"eval.checkpoint={out / 'checkpoints' / 'last.ckpt'}"), tmp_path / "e")
    assert again["eval/ap"] == pytest.approx(m["eval/ap"], abs=1e-6)


@pytest.mark.parametrize("ablation,model,loss", [("wo_lidar", "image_only", "refined"),
                                                 ("wo_refined_loss", "dual_stream", "lovasz_dense")])
def test_network_ablations_run_as_overrides(world: Path, tmp_path: Path, ablation, model, loss):
    cfg = _cfg(world, tmp_path, f"ablation={ablation}", "trainer.fast_dev_run=true", "eval.figures=0")
    assert (cfg.model.name, cfg.loss.name) == (model, loss)
    m = run(cfg, tmp_path / "run")
    assert "eval/iou" in m
    assert f"| {model}+{loss} |" in (tmp_path / "run" / "eval_table.md").read_text()


def test_train_without_labels_says_what_to_do(world: Path, tmp_path: Path):
    with pytest.raises(DataError, match="run stages=\\[label,train"):
        run(_cfg(world, tmp_path, "stages=[train]"), tmp_path / "run")
