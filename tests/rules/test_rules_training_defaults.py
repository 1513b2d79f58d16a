"""The training frames built from Python with their defaults are those a run builds: the
defaults of ``LabelledFrames`` equal ``conf/config.yaml``'s ``train`` block, and the training
stage hands that block's values over."""

from __future__ import annotations

import inspect
from pathlib import Path

import yaml

from trav.datasets.datamodule import LabelledFrames

CONF = Path(__file__).resolve().parents[2] / "conf" / "config.yaml"


def test_labelled_frames_defaults_equal_the_train_conf():
    train = yaml.safe_load(CONF.read_text())["train"]
    p = inspect.signature(LabelledFrames.__init__).parameters
    assert p["sparse_dilation"].default == train["sparse_dilation"] == 5
    assert list(p["crop_scale"].default) == train["crop_scale"] == [0.7, 1.0]
    assert p["jitter"].default == train["jitter"] == 0.2
    assert p["augment"].default is False  # evaluation frames are never augmented unless asked


def test_the_training_stage_passes_the_train_conf(folder_drive, tmp_path, monkeypatch):
    from hydra import compose, initialize_config_dir

    from trav.datasets import datamodule
    from trav.run import CONF_DIR
    from trav.stages.context import RunContext
    from trav.stages.train import training_data

    seen = {}

    class Captured(Exception):
        pass

    def capture(*args, **kwargs):
        seen.update(kwargs)
        raise Captured

    monkeypatch.setattr(datamodule, "TravDataModule", capture)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            "dataset=folder", f"dataset.root={folder_drive}", f"paths.labels_dir={tmp_path}",
            "train.jitter=0.05", "train.crop_scale=[0.5,0.9]", "train.sparse_dilation=3",
            "train.augment=false", "seed=11"])
    try:
        training_data(RunContext(cfg, tmp_path))
    except Captured:
        pass
    kw = seen["frames_kwargs"]
    assert (kw["jitter"], kw["crop_scale"], kw["sparse_dilation"], kw["seed"]) == (0.05, (0.5, 0.9), 3, 11)
    assert seen["augment"] is False and seen["seed"] == 11


def test_labelled_frames_built_with_defaults_hold_the_train_conf():
    """The same defaults through the constructor (mutmut runs only tests that call it)."""
    train = yaml.safe_load(CONF.read_text())["train"]
    fr = LabelledFrames([], None, image_size=(32, 24), mean=(0.5,) * 3, std=(0.5,) * 3)
    assert fr.sparse_dilation == train["sparse_dilation"] and fr.jitter == train["jitter"]
    assert list(fr.crop_scale) == train["crop_scale"] and fr.augment is False
    import numpy as np

    assert fr.rng.random() == np.random.default_rng(0).random()  # seed 0 by default
