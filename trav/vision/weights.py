"""Local weight files: the one-line "missing file" error and a loader for .pth/.safetensors.

trav never downloads weights at run time. Every network's weights come from a path in the
config (or from a pip package that ships them); a missing file raises
:class:`MissingWeightsError` whose one-line message names the file, where users usually get
it, and the config key that takes its path.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import torch

from trav.errors import MissingWeightsError  # noqa: F401  (re-exported: callers catch it here)


def require_file(path, *, what: str, source: str, config_key: str, example: str) -> Path:
    """``path`` as a Path when it is an existing file, else raise :class:`MissingWeightsError`.

    Args:
        path: configured path (None counts as missing).
        what: e.g. ``"SAM vit_h checkpoint"``.
        source: where users usually download it (a URL or a hint).
        config_key: the key that takes the path, e.g. ``"segmenter.checkpoint"``.
        example: the usual file name, e.g. ``"sam_vit_h_4b8939.pth"``.
    """
    if path is not None and Path(path).expanduser().is_file():
        return Path(path).expanduser()
    shown = example if path is None else str(path)
    raise MissingWeightsError(
        f"{what} not found: {shown} (download {example} from {source} and set "
        f"{config_key}=/path/to/{example})"
    )


def load_state_dict(path: Path) -> dict[str, torch.Tensor]:
    """Tensors of a ``.safetensors`` file or a torch ``.pth/.pt/.bin`` file, on the CPU.

    Torch files load with ``weights_only=True`` (no pickled code runs); a checkpoint that
    wraps its weights in ``{"state_dict": ...}`` or ``{"model": ...}`` is unwrapped.
    """
    path = Path(path)
    if path.suffix == ".safetensors":
        from safetensors.torch import load_file

        return load_file(str(path), device="cpu")
    sd = torch.load(str(path), map_location="cpu", weights_only=True)
    for key in ("state_dict", "model"):
        if isinstance(sd, Mapping) and key in sd and isinstance(sd[key], Mapping):
            sd = sd[key]
    if not isinstance(sd, Mapping):
        raise ValueError(f"{path} holds a {type(sd).__name__}, not a state dict")
    return dict(sd)


def load_strict(model: torch.nn.Module, state_dict: Mapping[str, torch.Tensor], path) -> None:
    """``model.load_state_dict(strict=True)`` with a one-line error naming ``path`` and the
    first missing/unexpected/mis-shaped keys (usually: the file is for another model size)."""
    own = model.state_dict()
    missing = [k for k in own if k not in state_dict]
    unexpected = [k for k in state_dict if k not in own]
    shape = [k for k in own if k in state_dict and tuple(state_dict[k].shape) != tuple(own[k].shape)]
    if missing or unexpected or shape:
        raise ValueError(
            f"{path} does not fit {type(model).__name__}: {len(missing)} missing keys "
            f"{missing[:3]}, {len(unexpected)} unexpected {unexpected[:3]}, "
            f"{len(shape)} with other shapes {shape[:3]} (is it for another model size?)"
        )
    model.load_state_dict(state_dict, strict=True)
