"""The LightningModule with a real Lightning Trainer on tiny random batches of the contract."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import lightning.pytorch as pl
import pytest
import torch
from torch.utils.data import DataLoader, Dataset

import trav.losses  # noqa: F401  (registers the losses)
import trav.models  # noqa: F401  (registers the networks)
from trav.models.module import TravLightningModule, warmup_cosine
from trav.registry import LOSSES, MODELS

REPO = Path(__file__).resolve().parents[1]
H, W = 64, 96


class ContractDataset(Dataset):
    """Random frames of the datamodule's batch contract: ground in the lower half is
    traversable, ~6% of the pixels hold a LiDAR point, some of them carry sparse labels."""

    def __init__(self, n: int = 4, H: int = H, W: int = W, seed: int = 0):
        self.n, self.H, self.W, self.seed = n, H, W, seed

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        g = torch.Generator().manual_seed(self.seed * 1000 + i)
        H, W = self.H, self.W
        dense = torch.zeros(H, W, dtype=torch.uint8)
        dense[H // 2 :] = 1
        dense[: H // 8] = 255
        active = torch.rand(1, H, W, generator=g) < 0.06
        lidar = torch.randn(5, H, W, generator=g)
        lidar[4] = lidar[4].abs() * 10 + 1
        lidar = lidar * active
        sparse = torch.full((H, W), 255, dtype=torch.uint8)
        lab = active[0] & (torch.rand(H, W, generator=g) < 0.5)
        sparse[lab] = dense[lab].clamp(max=1)
        dense_masked = dense.clone()
        dense_masked[H // 2 : H // 2 + 4] = 255
        return {"image": torch.randn(3, H, W, generator=g), "lidar": lidar, "dense": dense,
                "dense_masked": dense_masked, "sparse": sparse, "gt": dense.clone()}


def tiny_cfg(name: str) -> dict:
    cfg = {"name": name, "image_encoder": {"backbone": "tf_efficientnet_lite0", "weights": None},
           "decoder": {"channels": {2: 8, 4: 8, 8: 16, 16: 16, 32: 16}}}
    if name == "dual_stream":
        cfg["lidar_encoder"] = {"channels": [8, 8, 16, 16, 16, 16]}
    return cfg


def trainer(tmp_path: Path, **kw) -> pl.Trainer:
    args = dict(accelerator="cpu", devices=1, logger=False, enable_checkpointing=False,
                enable_progress_bar=False, enable_model_summary=False, default_root_dir=tmp_path,
                num_sanity_val_steps=0, deterministic="warn")
    args.update(kw)
    return pl.Trainer(**args)


def loaders(n: int = 4, bs: int = 2):
    return (DataLoader(ContractDataset(n), batch_size=bs),
            DataLoader(ContractDataset(2, seed=1), batch_size=bs))


def params_of(module: torch.nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in module.parameters()]).clone()


# every registered model with the paper's loss, and every registered loss on the paper's net:
# each plugin runs once (the full cross product grows as models x losses)
MODEL_LOSS_PAIRS = sorted({(m, "refined") for m in MODELS.names()}
                          | {("dual_stream", loss) for loss in LOSSES.names()})


@pytest.mark.parametrize(("model_name", "loss_name"), MODEL_LOSS_PAIRS)
def test_fast_dev_run_every_model_and_loss(tmp_path, model_name, loss_name):
    pl.seed_everything(0)
    module = TravLightningModule(tiny_cfg(model_name), {"name": loss_name})
    before = params_of(module.model)
    t = trainer(tmp_path, fast_dev_run=True)
    t.fit(module, *loaders())
    assert torch.isfinite(t.callback_metrics["train/loss"])
    assert "val/iou@0.5" in t.callback_metrics
    assert not torch.equal(before, params_of(module.model))  # the optimiser stepped


def test_pretrain_lidar_trains_only_the_lidar_stream(tmp_path):
    pl.seed_everything(0)
    module = TravLightningModule(tiny_cfg("dual_stream"), {"name": "refined"}, phase="pretrain_lidar")
    img, dec, lid = (params_of(m) for m in (module.model.image_encoder, module.model.decoder,
                                             module.model.lidar_encoder))
    trainer(tmp_path, max_epochs=1, limit_val_batches=0).fit(module, loaders()[0])
    assert torch.equal(img, params_of(module.model.image_encoder))
    assert torch.equal(dec, params_of(module.model.decoder))
    assert not torch.equal(lid, params_of(module.model.lidar_encoder))
    module.set_phase("fuse")  # then the paper's end-to-end training
    t = trainer(tmp_path, fast_dev_run=True)
    t.fit(module, *loaders())
    assert not torch.equal(img, params_of(module.model.image_encoder))
    with pytest.raises(ValueError, match="no LiDAR encoder"):
        TravLightningModule(tiny_cfg("image_only"), {"name": "refined"}, phase="pretrain_lidar")


def test_warmup_then_cosine_per_step(tmp_path):
    f = [warmup_cosine(s, warmup_steps=4, total_steps=12, min_factor=0.0) for s in range(12)]
    assert f[0] == pytest.approx(0.25) and f[3] == pytest.approx(1.0) and f[4] == pytest.approx(1.0)
    assert all(a > b for a, b in zip(f[4:], f[5:], strict=False)) and f[-1] < 0.05
    lrs = []

    class Record(pl.Callback):
        def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
            lrs.append(trainer.optimizers[0].param_groups[0]["lr"])

    module = TravLightningModule(tiny_cfg("image_only"), {"name": "lovasz_dense"}, lr=1e-3)
    trainer(tmp_path, max_epochs=3, limit_val_batches=0, callbacks=[Record()]).fit(
        module, DataLoader(ContractDataset(4), batch_size=1))  # 4 steps per epoch
    assert len(lrs) == 12
    assert lrs[0] == pytest.approx(0.25e-3) and lrs[3] == pytest.approx(1e-3)  # one warm-up epoch
    assert lrs[4] == pytest.approx(1e-3) and lrs[-1] < 0.1e-3


def test_checkpoint_resume_and_predict(tmp_path):
    pl.seed_everything(0)
    module = TravLightningModule(tiny_cfg("dual_stream"), {"name": "refined"})
    t = trainer(tmp_path, max_epochs=1, enable_checkpointing=True, limit_val_batches=1)
    t.fit(module, *loaders())
    ckpt = t.checkpoint_callback.best_model_path or t.checkpoint_callback.last_model_path
    assert ckpt and Path(ckpt).is_file()
    t2 = trainer(tmp_path, max_epochs=2, enable_checkpointing=True, limit_val_batches=1)
    resumed = TravLightningModule(tiny_cfg("dual_stream"), {"name": "refined"})
    t2.fit(resumed, *loaders(), ckpt_path=ckpt)
    assert t2.current_epoch == 2 and t2.global_step == 4
    loaded = TravLightningModule.load_from_checkpoint(ckpt).eval()
    module.eval()
    batch = next(iter(loaders()[1]))
    with torch.no_grad():
        p1 = module.predict_step(batch, 0)
        p2 = loaded.predict_step(batch, 0)
    assert p1.shape == (2, H, W) and (p1 >= 0).all() and (p1 <= 1).all()
    torch.testing.assert_close(p1, p2)
    preds = trainer(tmp_path).predict(loaded, loaders()[1])
    assert preds[0].shape == (2, H, W)


DDP_SCRIPT = textwrap.dedent("""
    import sys, torch
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate
    from torch.utils.data import DataLoader
    from tests.test_module import ContractDataset, tiny_cfg
    from trav.models.module import TravLightningModule
    import lightning.pytorch as pl

    out = sys.argv[1]
    with initialize_config_dir(config_dir="{conf}", version_base="1.3"):
        cfg = compose(config_name="config", overrides=["trainer=ddp_cpu"])
    pl.seed_everything(0)
    trainer = instantiate(cfg.trainer, max_epochs=1, logger=False, enable_checkpointing=False,
                          enable_progress_bar=False, default_root_dir=out, limit_val_batches=1)
    module = TravLightningModule(tiny_cfg("dual_stream"), {{"name": "refined"}})
    trainer.fit(module, DataLoader(ContractDataset(8), batch_size=2),
                DataLoader(ContractDataset(4, seed=1), batch_size=2))
    w = torch.cat([p.detach().flatten() for p in module.parameters()])
    torch.save(w, f"{{out}}/weights_rank{{trainer.global_rank}}.pt")
    assert trainer.world_size == 2 and trainer.global_step == 2, (trainer.world_size, trainer.global_step)
    # the datamodule's loader without workers, on each rank: its first augmented image
    from tests.test_datamodule_seeding import _frames
    from trav.datasets.datamodule import make_loader
    assert torch.distributed.is_initialized()
    first = next(iter(make_loader(_frames(), batch_size=1, shuffle=False, num_workers=0, seed=0)))["image"]
    torch.save(first, f"{{out}}/augmented_rank{{trainer.global_rank}}.pt")
""")


def test_ddp_two_cpu_processes(tmp_path):
    """conf/trainer/ddp_cpu.yaml: two processes (Lightning's ddp, gloo) end with equal weights."""
    script = tmp_path / "ddp_fit.py"
    script.write_text(DDP_SCRIPT.format(conf=REPO / "conf"))
    env = dict(os.environ, PYTHONPATH=f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
               OMP_NUM_THREADS="1", WANDB_MODE="disabled")
    res = subprocess.run([sys.executable, str(script), str(tmp_path)], cwd=REPO, env=env,
                         capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-3000:]
    w0, w1 = (torch.load(tmp_path / f"weights_rank{r}.pt") for r in (0, 1))
    torch.testing.assert_close(w0, w1)  # gradients were all-reduced
    # with num_workers=0 the ranks augment differently (one seed for all ranks repeated them)
    a0, a1 = (torch.load(tmp_path / f"augmented_rank{r}.pt") for r in (0, 1))
    assert not torch.equal(a0, a1)
    from tests.test_datamodule_seeding import _images
    assert torch.equal(a0, _images(num_workers=0)[:1])  # rank 0 is the one-process stream
