"""``stages=[train]``: train the configured network on the label store's training labels.

The labels are those of this run's ``labeler`` (+ backends) on the dataset's ``train``
split, i.e. the store ``stages=[label]`` wrote; the Lightning ``Trainer``, its logger and a
checkpoint callback come from config. Checkpoints go to ``<run>/checkpoints/`` (``last.ckpt``
is what ``eval`` loads); ``train.resume=PATH`` continues a killed run.
"""

from __future__ import annotations

import logging
import time

from hydra.utils import instantiate
from omegaconf import OmegaConf

from trav.errors import ConfigError, DataError
from trav.stages.context import RunContext
from trav.stages.label import label_store

log = logging.getLogger("trav.train")


def _plain(node) -> dict:
    return OmegaConf.to_container(node, resolve=True)


def training_data(ctx: RunContext):
    """The run's :class:`TravDataModule` for training (train split + its labels)."""
    from trav.datasets.datamodule import TravDataModule
    from trav.models.image_encoder import image_normalization

    tcfg = ctx.cfg.train
    store = label_store(ctx)
    mean, std = image_normalization(ctx.cfg.model.image_encoder.backbone)
    dm = TravDataModule(ctx.dataset.sequences("train"), [], store, augment=bool(tcfg.augment),
                        frames_kwargs={"image_size": list(tcfg.image_size), "mean": mean, "std": std,
                                       "sparse_dilation": int(tcfg.sparse_dilation), "seed": int(ctx.cfg.seed),
                                       "crop_scale": tuple(float(s) for s in tcfg.crop_scale),
                                       "jitter": float(tcfg.jitter)},
                        batch_size=int(tcfg.batch_size), num_workers=int(tcfg.num_workers), seed=int(ctx.cfg.seed))
    if len(dm.train_set) == 0:
        raise DataError(
            f"no labels in {store.root} for the train split; run stages=[label,train,...] with "
            "the same dataset and labeler settings first"
        )
    return dm


def _logs_note(ctx: RunContext, phase: str) -> str:
    """``", logs/<phase>"`` where this phase writes logs (a logger, and not a smoke run)."""
    if ctx.cfg.get("logger") is None or ctx.fast_dev_run:
        return ""
    return f", logs/{phase}"


def make_logger(ctx: RunContext, phase: str):
    """The configured experiment logger for one training phase, writing to ``logs/<phase>/``
    (``pretrain_lidar`` or ``train``) instead of Lightning's unexplained ``version_N``."""
    if ctx.cfg.get("logger") is None:
        return False
    target = str(ctx.cfg.logger.get("_target_", ""))
    if target.endswith(("CSVLogger", "TensorBoardLogger")):  # <save_dir>/<name>/<version>/
        return instantiate(ctx.cfg.logger, save_dir=str(ctx.out_dir / "logs"), name=phase, version="")
    # other loggers (W&B) keep their own layout under logs/; the phase is the run's name
    name = ctx.cfg.logger.get("name") or phase
    return instantiate(ctx.cfg.logger, save_dir=str(ctx.out_dir / "logs"), name=name)


def make_trainer(ctx: RunContext, *, max_epochs: int | None = None, checkpoints: bool = True,
                 phase: str = "train"):
    import lightning.pytorch as pl
    from lightning.pytorch.callbacks import ModelCheckpoint

    from trav.quiet import single_lightning_console

    single_lightning_console()
    cfg = ctx.cfg
    if cfg.get("trainer") is None:
        raise ConfigError("stages=[train] needs a trainer config: trainer=default")
    logger = make_logger(ctx, phase)
    callbacks = []
    overrides: dict = {"default_root_dir": str(ctx.out_dir), "logger": logger}
    if phase != "train":  # one model summary per run (the fused network's), not one per phase
        overrides["enable_model_summary"] = False
    if checkpoints and not cfg.trainer.get("fast_dev_run"):
        callbacks.append(ModelCheckpoint(dirpath=str(ctx.out_dir / "checkpoints"), save_last=True,
                                         save_top_k=0, every_n_epochs=1))
    else:
        overrides["enable_checkpointing"] = False
    if max_epochs is not None:
        overrides["max_epochs"] = max_epochs
    pl.seed_everything(int(cfg.seed), workers=True)
    return instantiate(cfg.trainer, callbacks=callbacks, **overrides)


def run_train(ctx: RunContext) -> dict[str, float]:
    from trav.models.module import TravLightningModule

    cfg, tcfg = ctx.cfg, ctx.cfg.train
    if cfg.get("model") is None or cfg.get("loss") is None:
        raise ConfigError("stages=[train] needs model= and loss= (e.g. model=dual_stream loss=refined)")
    dm = training_data(ctx)
    module = TravLightningModule(_plain(cfg.model), _plain(cfg.loss), lr=float(tcfg.lr),
                                 weight_decay=float(tcfg.weight_decay), optimizer=str(tcfg.optimizer),
                                 warmup_epochs=float(tcfg.warmup_epochs),
                                 image_size=list(tcfg.image_size))
    t0 = time.perf_counter()
    if tcfg.pretrain_lidar.enabled and getattr(module.model, "uses_lidar", False):
        module.set_phase("pretrain_lidar")
        log.info("pretraining the LiDAR encoder on the sparse LiDAR labels (%d epochs%s)",
                 int(tcfg.pretrain_lidar.epochs), _logs_note(ctx, "pretrain_lidar"))
        make_trainer(ctx, max_epochs=int(tcfg.pretrain_lidar.epochs), checkpoints=False,
                     phase="pretrain_lidar").fit(module, datamodule=dm)
        module.set_phase("fuse")
    log.info("training %s with %s (%d epochs%s)", cfg.model.name, cfg.loss.name,
             int(cfg.trainer.get("max_epochs") or 0), _logs_note(ctx, "train"))
    trainer = make_trainer(ctx)
    trainer.fit(module, datamodule=dm, ckpt_path=tcfg.resume)
    ctx.state["module"] = module
    ckpt = ctx.out_dir / "checkpoints" / "last.ckpt"
    if ckpt.is_file():
        ctx.state["checkpoint"] = ckpt
    out = {"train/frames": float(len(dm.train_set)), "train/epochs": float(trainer.current_epoch),
           "train/seconds": time.perf_counter() - t0}
    loss = trainer.callback_metrics.get("train/loss")
    if loss is not None:
        out["train/loss"] = float(loss)
    return out
