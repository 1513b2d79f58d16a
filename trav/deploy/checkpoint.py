"""Reading a trav checkpoint without Hydra: the network, its input size and its threshold.

A checkpoint written by ``stages=[train]`` is a Lightning checkpoint whose hyper-parameters
(:class:`trav.models.module.TravLightningModule`) hold the network's config (``model_cfg``)
and the training resolution (``image_size``). It is read with ``torch.load(weights_only=True)``
(tensors and plain containers only: nothing in the file is executed). The eval stage adds the
best-F1 threshold under :data:`EVAL_KEY` (:func:`store_eval_threshold`).
"""

from __future__ import annotations

import copy
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from trav.errors import TravError

log = logging.getLogger("trav.deploy")

#: top-level checkpoint key the eval stage writes: ``{"threshold", "f1", "split"}``
EVAL_KEY = "trav_eval"


class CheckpointError(TravError, ValueError):
    """A file that is not a loadable trav checkpoint (one line: which file, why, what to do)."""


class CheckpointNotFoundError(CheckpointError, FileNotFoundError):
    """No file at the checkpoint path (the message names the setting that takes the path)."""


#: the setting that names the checkpoint, for the hints of the errors (callers pass their own)
DEFAULT_SOURCE = "predict.checkpoint=PATH"


@dataclass
class LoadedNetwork:
    """A network rebuilt from a checkpoint.

    Attributes:
        model: the registered network (``MODELS``), in eval mode, on the CPU.
        model_cfg: its config (``conf/model/<name>.yaml`` as trained, image weights dropped).
        image_size: the training resolution ``(W, H)``.
        threshold: the eval stage's best-F1 threshold, or ``None`` where it never ran.
        path: the checkpoint file.
    """

    model: nn.Module
    model_cfg: dict
    image_size: tuple[int, int]
    threshold: float | None
    path: Path | None


def _first_line(e: Exception) -> str:
    """The first line of an exception's message (an empty or truncated file raises an
    ``EOFError`` with no message at all)."""
    return (str(e).splitlines() or [""])[0][:160]


def _read(path: Path, source: str = DEFAULT_SOURCE) -> dict:
    if path.is_dir():
        raise CheckpointNotFoundError(f"{path}: is a folder, not a checkpoint file; pass a .ckpt file "
                                      f"(e.g. <run>/checkpoints/last.ckpt) as {source}")
    if not path.is_file():
        raise CheckpointNotFoundError(f"{path}: checkpoint not found (it is written by stages=[train] to "
                                      f"<run>/checkpoints/last.ckpt); pass {source}")
    try:
        ckpt = torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception as e:  # pickle errors name objects weights_only refuses
        raise CheckpointError(f"{path}: not a trav checkpoint ({type(e).__name__}: "
                              f"{_first_line(e)}); pass a file written by stages=[train]") from None
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt or \
            "model_cfg" not in (ckpt.get("hyper_parameters") or {}):
        raise CheckpointError(f"{path}: not a trav checkpoint (no state_dict with model_cfg "
                              "hyper-parameters); pass a file written by stages=[train]")
    return ckpt


def _run_image_size(path: Path) -> tuple[int, int] | None:
    """``train.image_size`` of the run a checkpoint sits in (``<run>/checkpoints/x.ckpt``), for
    checkpoints written before the size was kept in their hyper-parameters."""
    cfg = path.resolve().parent.parent / "config.yaml"
    if not cfg.is_file():
        return None
    import yaml

    size = ((yaml.safe_load(cfg.read_text()) or {}).get("train") or {}).get("image_size")
    return (int(size[0]), int(size[1])) if size else None


def stored_threshold(ckpt: dict, path: Path | None) -> float | None:
    """The eval stage's threshold: in the checkpoint, else in its ``<ckpt>.eval.json`` sidecar."""
    rec, where = ckpt.get(EVAL_KEY), f"{path}: its {EVAL_KEY} record"
    side = None if path is None else Path(f"{path}.eval.json")
    if rec is None and side is not None and side.is_file():
        where = f"{side}"
        try:
            rec = json.loads(side.read_text())
        except (ValueError, OSError) as e:
            raise CheckpointError(f"{side}: unreadable eval sidecar ({_first_line(e)}); delete it and "
                                  "rerun stages=[eval], or pass the threshold explicitly") from None
    if rec is None:
        return None
    try:
        thr = float(rec["threshold"])
    except (KeyError, TypeError, ValueError):
        raise CheckpointError(f"{where} has no numeric threshold (got {str(rec)[:80]}); rerun "
                              "stages=[eval] on it, or pass the threshold explicitly") from None
    if not 0.0 <= thr <= 1.0:
        raise CheckpointError(f"{where}: threshold {thr} is not a probability in [0, 1]; rerun stages=[eval]")
    return thr


def checkpoint_threshold(path: str | Path, *, source: str = DEFAULT_SOURCE) -> float | None:
    """The eval stage's best-F1 threshold stored with the checkpoint at ``path`` (``None`` where
    the eval stage never ran on it), without building the network."""
    path = Path(path)
    return stored_threshold(_read(path, source), path)


def build_network(model_cfg: dict, *, lidar_backend: str | None = None) -> nn.Module:
    """The registered network of ``model_cfg`` without loading any pretrained image weights
    (the checkpoint's state dict replaces them; a robot may not have the weight file)."""
    import trav.models  # noqa: F401  (registers the networks)
    from trav.registry import MODELS

    cfg = copy.deepcopy(model_cfg)
    if isinstance(cfg.get("image_encoder"), dict):
        cfg["image_encoder"]["weights"] = None
    if lidar_backend is not None and "lidar_encoder" in cfg:
        cfg["lidar_encoder"] = {**(cfg["lidar_encoder"] or {}), "backend": lidar_backend}
    return MODELS.build(cfg)


def load_network(path: str | Path, *, image_size: tuple[int, int] | None = None,
                 lidar_backend: str | None = None, source: str = DEFAULT_SOURCE) -> LoadedNetwork:
    """Rebuild the network of a trav checkpoint (any registered model).

    Args:
        path: a checkpoint written by ``stages=[train]``.
        image_size: ``(W, H)`` to use where the checkpoint does not record its training size
            (and no ``config.yaml`` of its run lies beside it).
        lidar_backend: override the LiDAR encoder's ``backend`` (``dense`` for export).
        source: the setting that names the path, for the errors' hints (``map.checkpoint=PATH``).

    Raises:
        CheckpointNotFoundError (a ``FileNotFoundError``): no such file. CheckpointError: an
            empty, truncated or text file, another project's file, a config or weights this
            code does not know, no image size, a malformed eval record. Both are
            :class:`~trav.errors.TravError` (one line on the command line).
    """
    path = Path(path)
    ckpt = _read(path, source)
    hp = ckpt["hyper_parameters"]
    model_cfg = dict(hp["model_cfg"])
    name = model_cfg.get("name")
    try:
        model = build_network(model_cfg, lidar_backend=lidar_backend)
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path}: its model config {name!r} is not one this trav version "
                              f"builds ({_first_line(e)}); use the trav version that "
                              "trained it or retrain") from None
    state = {k[len("model."):]: v for k, v in ckpt["state_dict"].items() if k.startswith("model.")}
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as e:
        raise CheckpointError(f"{path}: weights do not fit model {name!r} of this trav version "
                              f"({str(e).splitlines()[1 if len(str(e).splitlines()) > 1 else 0].strip()[:160]}); "
                              "use the trav version that trained it or retrain") from None
    size = hp.get("image_size") or _run_image_size(path) or image_size
    if size is None:
        raise CheckpointError(f"{path}: records no training image size and has no run config.yaml "
                              "beside it; pass image_size=(W, H) (the run's train.image_size)")
    model.eval()
    return LoadedNetwork(model, model_cfg, (int(size[0]), int(size[1])),
                         stored_threshold(ckpt, path), path)


def store_eval_threshold(path: str | Path, threshold: float, *, f1: float, split: str) -> Path:
    """Record the eval stage's best-F1 threshold in the checkpoint (key :data:`EVAL_KEY`; Lightning
    ignores the extra key on resume), replacing the file atomically; where it cannot be
    rewritten (read-only folder, content ``weights_only`` refuses), beside it in
    ``<ckpt>.eval.json``. Returns the file written."""
    path = Path(path)
    rec = {"threshold": float(threshold), "f1": float(f1), "split": str(split)}
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        ckpt = torch.load(str(path), map_location="cpu", weights_only=True)
        ckpt[EVAL_KEY] = rec
        torch.save(ckpt, str(tmp))
        os.replace(tmp, path)
        return path
    except Exception as e:  # read-only, or content weights_only will not rewrite: never fail eval
        tmp.unlink(missing_ok=True)
        side = Path(f"{path}.eval.json")
        log.warning("%s: cannot rewrite (%s); threshold written to %s", path, e, side)
        side.write_text(json.dumps(rec, indent=2))
        return side
