"""The LightningModule that trains a registered network with a registered loss.

Batch contract (dict, B frames, image H x W), from the datamodule:
``image`` (B, 3, H, W) float32 normalised; ``lidar`` (B, 5, H, W) float32; ``dense``,
``dense_masked``, ``sparse`` (B, H, W) uint8 1/0/255; optional ``gt`` (B, H, W) uint8.

Two phases (``phase``):

* ``"fuse"``: the network end to end with the configured loss (the paper's training);
* ``"pretrain_lidar"``: the paper's LiDAR-encoder pretraining: the LiDAR encoder and a small
  head (:class:`LidarPretrainHead`) on ``sparse`` with BCE; the other parameters are left
  out of the optimiser. The train stage fits this phase first, then calls
  ``set_phase("fuse")`` and fits again with a fresh Trainer.
"""

from __future__ import annotations

import math
from typing import Any

import lightning.pytorch as pl
import torch
import torch.nn.functional as F
from torch import nn

from trav.losses.refined import sparse_bce
from trav.registry import LOSSES, MODELS

PHASES = ("fuse", "pretrain_lidar")


class LidarPretrainHead(nn.Module):
    """Per-scale 1x1 projections of the LiDAR pyramid, upsampled to (H, W), summed, and a
    1x1 logit: (list of (B, C_i, h_i, w_i)) -> (B, 1, H, W)."""

    def __init__(self, channels: list[int], width: int = 16):
        super().__init__()
        self.proj = nn.ModuleList(nn.Conv2d(c, width, 1) for c in channels)
        self.out = nn.Conv2d(width, 1, 1)

    def forward(self, feats: list[torch.Tensor], size: tuple[int, int]) -> torch.Tensor:
        x = sum(F.interpolate(p(f), size=size, mode="bilinear", align_corners=False)
                for p, f in zip(self.proj, feats, strict=True))
        return self.out(F.relu(x))


def warmup_cosine(step: int, *, warmup_steps: int, total_steps: int, min_factor: float) -> float:
    """LR factor: linear warm-up over ``warmup_steps``, then cosine decay to ``min_factor``."""
    if step < warmup_steps:
        return (step + 1) / warmup_steps
    t = min(1.0, (step - warmup_steps) / max(1, total_steps - warmup_steps))
    return min_factor + (1.0 - min_factor) * 0.5 * (1.0 + math.cos(math.pi * t))


class TravLightningModule(pl.LightningModule):
    """Trains ``MODELS.build(model_cfg)`` with ``LOSSES.build(loss_cfg)``.

    Args:
        model_cfg: ``{name: dual_stream | image_only, **kwargs}`` (``conf/model/*.yaml``).
        loss_cfg: ``{name: refined | lovasz_dense, **kwargs}`` (``conf/loss/*.yaml``).
        lr: peak learning rate (paper: 1e-3).
        weight_decay: AdamW weight decay.
        optimizer: ``"adamw"`` or ``"adam"``.
        warmup_epochs: linear warm-up length in epochs (paper: 1), then cosine per step.
        min_lr_factor: the cosine's final LR as a fraction of ``lr``.
        phase: ``"fuse"`` or ``"pretrain_lidar"`` (see the module docstring).
        ignore_index: label value ignored by the metrics and the pretraining loss.
        image_size: the training resolution ``[W, H]`` (``train.image_size``), kept in the
            checkpoint's hyper-parameters so that :class:`trav.deploy.predictor.Predictor`
            resizes a camera frame to it; ``None`` where unknown (old checkpoints).
    """

    def __init__(
        self,
        model_cfg: dict[str, Any],
        loss_cfg: dict[str, Any],
        *,
        lr: float = 1e-3,
        weight_decay: float = 1e-4,
        optimizer: str = "adamw",
        warmup_epochs: float = 1.0,
        min_lr_factor: float = 0.0,
        phase: str = "fuse",
        ignore_index: int = 255,
        image_size: list[int] | tuple[int, int] | None = None,
    ):
        super().__init__()
        from omegaconf import DictConfig, OmegaConf

        model_cfg, loss_cfg = (OmegaConf.to_container(c, resolve=True) if isinstance(c, DictConfig)
                               else dict(c) for c in (model_cfg, loss_cfg))
        self.save_hyperparameters({"model_cfg": model_cfg, "loss_cfg": loss_cfg, "lr": lr,
                                   "weight_decay": weight_decay, "optimizer": optimizer,
                                   "warmup_epochs": warmup_epochs, "min_lr_factor": min_lr_factor,
                                   "phase": phase, "ignore_index": ignore_index,
                                   "image_size": None if image_size is None else [int(v) for v in image_size]})
        self.model = MODELS.build(model_cfg)
        self.loss_fn = LOSSES.build(loss_cfg)
        # a LiDAR model without a LiDAR encoder (ftfoot) has nothing to pretrain
        self.lidar_head = (LidarPretrainHead(self.model.lidar_encoder.channels)
                           if getattr(self.model, "uses_lidar", False)
                           and hasattr(self.model, "lidar_encoder") else None)
        self.phase = "fuse"
        self.set_phase(phase)

    def set_phase(self, phase: str) -> None:
        if phase not in PHASES:
            raise ValueError(f"phase must be one of {PHASES}, got {phase!r}")
        if phase == "pretrain_lidar" and self.lidar_head is None:
            raise ValueError(f"model {self.hparams.model_cfg['name']!r} has no LiDAR encoder "
                             "to pretrain; set train.pretrain_lidar=false")
        self.phase = phase
        self.hparams.phase = phase
        # parameters a phase does not use must not require grad: DDP fails on unused ones
        trainable = {id(p) for p in self._trainable()}
        for p in self.parameters():
            p.requires_grad_(id(p) in trainable)
        if phase == "fuse":
            self.train()  # undo the pretraining's frozen (eval-mode) image stream

    def forward(self, image: torch.Tensor, lidar: torch.Tensor | None = None) -> torch.Tensor:
        """(B, 3, H, W), (B, 5, H, W) -> logits (B, 1, H, W)."""
        return self.model(image, lidar)

    def _logits(self, batch: dict) -> torch.Tensor:
        lidar = batch.get("lidar") if getattr(self.model, "uses_lidar", False) else None
        return self(batch["image"], lidar)

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        B = batch["image"].shape[0]
        if self.phase == "pretrain_lidar":
            feats = self.model.lidar_encoder(batch["lidar"])
            logits = self.lidar_head(feats, tuple(batch["lidar"].shape[-2:]))
            loss = sparse_bce(logits, batch["sparse"], ignore_index=self.hparams.ignore_index)
            parts = {}
        else:
            logits = self._logits(batch)
            loss, parts = self.loss_fn(logits, batch)
        prefix = f"{stage}/" if self.phase == "fuse" else f"{stage}_pretrain/"
        self.log(f"{prefix}loss", loss, prog_bar=True, batch_size=B, sync_dist=stage != "train")
        for k, v in parts.items():
            self.log(f"{prefix}{k}", v, batch_size=B, sync_dist=stage != "train")
        if stage == "val" and self.phase == "fuse" and "gt" in batch:
            self.log("val/iou@0.5", self._iou(logits, batch["gt"]), prog_bar=True, batch_size=B,
                     sync_dist=True)
        return loss

    def _iou(self, logits: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
        """IoU of the traversable class at probability 0.5 (a quick monitor; the eval stage
        reports the paper's metrics at the best-F1 threshold)."""
        valid = gt != self.hparams.ignore_index
        pred = (logits[:, 0] > 0) & valid
        pos = (gt == 1) & valid
        inter = (pred & pos).sum().float()
        union = (pred | pos).sum().float()
        return inter / union.clamp_min(1.0)

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "val")

    def predict_step(self, batch: dict, batch_idx: int, dataloader_idx: int = 0) -> torch.Tensor:
        """Traversability probabilities (B, H, W) float32 in [0, 1]."""
        return torch.sigmoid(self._logits(batch)[:, 0].float())

    def _trainable(self) -> list[nn.Parameter]:
        if self.phase == "pretrain_lidar":
            mods = [self.model.lidar_encoder, self.lidar_head]
            return [p for m in mods for p in m.parameters()]
        return list(self.model.parameters())

    def on_train_epoch_start(self) -> None:
        # in pretraining only the LiDAR stream is trained; keep the rest's BN statistics frozen
        # (set_phase("fuse") switches the whole network back: Lightning keeps each
        # submodule's mode across fit() calls)
        if self.phase == "pretrain_lidar":
            self.model.eval()
            self.model.lidar_encoder.train()

    def configure_optimizers(self):
        hp = self.hparams
        opt_cls = {"adamw": torch.optim.AdamW, "adam": torch.optim.Adam}.get(hp.optimizer)
        if opt_cls is None:
            raise ValueError(f"optimizer must be adamw or adam, got {hp.optimizer!r}")
        opt = opt_cls(self._trainable(), lr=hp.lr, weight_decay=hp.weight_decay)
        total = max(1, int(self.trainer.estimated_stepping_batches))
        epochs = self.trainer.max_epochs if (self.trainer.max_epochs or 0) > 0 else 1
        warmup = max(1, round(hp.warmup_epochs * total / epochs)) if hp.warmup_epochs > 0 else 0
        sched = torch.optim.lr_scheduler.LambdaLR(
            opt, lambda s: warmup_cosine(s, warmup_steps=warmup, total_steps=total,
                                         min_factor=hp.min_lr_factor))
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}
