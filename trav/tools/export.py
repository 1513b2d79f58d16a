"""Export a trained network as one self-contained file, and check it against the eager model.

    python -m trav.tools.export outputs/.../checkpoints/last.ckpt net.pt   --format torchscript
    python -m trav.tools.export outputs/.../checkpoints/last.ckpt net.onnx --format onnx

The file maps the network's inputs to logits, ``backend=dense`` LiDAR path, batch 1, at the
training size (ONNX: only that size; TorchScript also runs other sizes, but the network was
trained at this one):

* ``image``: (1, 3, H, W) float32 RGB, ``(rgb / 255 - mean) / std``;
* ``lidar``: (1, 5, H, W) float32 ``x, y, z, r, d`` camera-plane LiDAR input (absent for an
  image-only network);
* ``logits``: (1, 1, H, W) float32; ``sigmoid(logits)`` is the traversability probability.

Its metadata (TorchScript: the extra file ``trav.json``; ONNX: the ``trav`` metadata prop)
holds the input size ``[W, H]``, ``mean``, ``std``, the input and output names, the model
config and the eval stage's threshold. Build the inputs with
:func:`trav.datasets.inputs.frame_inputs` and :func:`~trav.datasets.inputs.normalise_image`.

After writing, the file is loaded back (``torch.jit.load`` / onnxruntime) and run on a real
frame of the checkpoint's run (the first frame of its dataset's test split, from the
``config.yaml`` of the run the checkpoint sits in, or ``--config``); the largest absolute
logit difference from the eager model is printed, and the command fails above ``--tol``.
ONNX goes through ``torch.onnx.export``'s TorchScript-based exporter (``dynamo=False``: the
dynamo exporter needs ``onnxscript``); ``pip install -e .[export]`` brings onnx and onnxruntime.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import warnings
from collections.abc import Sequence as Seq
from pathlib import Path

import numpy as np
import torch

from trav.errors import ConfigError, DataError, TravError, one_line

log = logging.getLogger("trav.export")

FORMATS = ("torchscript", "onnx")


def metadata(net, predictor) -> dict:
    """What a user of the file needs: input names and size, normalisation, threshold."""
    names = ["image", "lidar"] if predictor.uses_lidar else ["image"]
    return {"trav_export": 1, "model": net.model_cfg.get("name"), "model_cfg": net.model_cfg,
            "input_size": list(net.image_size), "inputs": names, "outputs": ["logits"],
            "mean": predictor.mean.ravel().tolist(), "std": predictor.std.ravel().tolist(),
            "lidar_channels": ["x", "y", "z", "r", "d"], "threshold": predictor.threshold,
            # "eval": the eval stage's best-F1 threshold; "default": none stored, 0.5 used
            "threshold_source": "eval" if net.threshold is not None else "default",
            "checkpoint": str(net.path)}


def example_frame(ckpt: Path, config: Path | None, split: str):
    """``(frame, description)``: the first frame of the run's dataset split, or ``(None, why)``."""
    cfg_path = config or ckpt.resolve().parent.parent / "config.yaml"
    if not cfg_path.is_file():
        return None, f"no run config at {cfg_path} (pass --config RUN/config.yaml)"
    from omegaconf import OmegaConf

    import trav  # noqa: F401  (registers the datasets)
    from trav.stages.context import build_dataset

    ds = build_dataset(OmegaConf.load(cfg_path).dataset)
    try:
        seqs = ds.sequences(split)
    except ValueError:
        seqs = ds.sequences("all")
    frame = seqs[0][0]
    return frame, f"frame {frame.key} of {cfg_path}"


def _inputs(predictor, frame) -> tuple[torch.Tensor, ...]:
    """The network's inputs for ``frame`` (the predictor's own preprocessing), or for a random
    image and scan when there is no frame."""
    if frame is None:
        W, H = predictor.size
        g = torch.Generator().manual_seed(0)
        image = torch.randn(1, 3, H, W, generator=g)
        lidar = torch.randn(1, 5, H, W, generator=g) * (torch.rand(1, 1, H, W, generator=g) < 0.05)
        lidar[:, 4] = lidar[:, 4].abs()
    else:
        predictor(frame.image, frame.points, frame.calib)
        image, lidar = predictor._buf["image"].clone(), predictor._buf["lidar"].clone()
    return (image, lidar) if predictor.uses_lidar else (image,)


def _write_torchscript(model, args, out: Path, meta: dict):
    ts = torch.jit.trace(model, args, check_trace=False)
    torch.jit.save(ts, str(out), _extra_files={"trav.json": json.dumps(meta)})
    extra = {"trav.json": ""}
    loaded = torch.jit.load(str(out), map_location="cpu", _extra_files=extra)
    back = json.loads(extra["trav.json"])
    with torch.inference_mode():
        return loaded(*args).numpy(), back


def _write_onnx(model, args, out: Path, meta: dict, names: list[str]):
    import onnx
    import onnxruntime as ort

    torch.onnx.export(model, args, str(out), input_names=names, output_names=["logits"],
                      opset_version=17, dynamo=False)
    proto = onnx.load(str(out))
    onnx.helper.set_model_props(proto, {"trav": json.dumps(meta)})
    onnx.save(proto, str(out))
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    back = json.loads(sess.get_modelmeta().custom_metadata_map["trav"])
    got = sess.run(None, {n: a.numpy() for n, a in zip(names, args, strict=True)})[0]
    return got, back


def export(checkpoint: str | Path, out: str | Path, fmt: str = "torchscript", *,
           config: str | Path | None = None, split: str = "test") -> dict:
    """Write ``out`` and compare it with the eager model.

    Returns ``{"path", "format", "max_abs_diff", "on", "metadata"}`` (``metadata`` as read
    back from the written file).
    """
    from trav.deploy.checkpoint import load_network
    from trav.deploy.predictor import Predictor

    if fmt not in FORMATS:
        raise ConfigError(f"--format: must be one of {FORMATS}, got {fmt!r}")
    ckpt, out = Path(checkpoint), Path(out)
    if out.is_dir():
        raise DataError(f"{out}: is a folder; pass the file to write as OUT, e.g. {out / ('net.onnx' if fmt == 'onnx' else 'net.pt')}")
    if fmt == "onnx":
        try:
            import onnx  # noqa: F401
            import onnxruntime  # noqa: F401
        except ImportError as e:
            raise ConfigError(f"--format onnx: needs onnx and onnxruntime ({e.name} is not installed); "
                              "pip install -e '.[export]', or use --format torchscript") from None
    net = load_network(ckpt, lidar_backend="dense", source="another CHECKPOINT argument")
    thr = net.threshold if net.threshold is not None else 0.5
    predictor = Predictor(net.model, net.image_size, threshold=thr, device="cpu")
    frame, where = example_frame(ckpt, None if config is None else Path(config), split)
    if frame is None:
        where = f"a random input ({where})"
    args = _inputs(predictor, frame)
    model = net.model.eval()
    with torch.inference_mode():
        ref = model(*args).numpy()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise DataError(f"{out.parent}: cannot create the output folder ({e.strerror or e}); pass another OUT") from None
    meta = metadata(net, predictor)
    with warnings.catch_warnings():
        # the trace records the training size's shapes as constants, which is the contract here
        # (batch 1 at input_size); torch's deprecation notes about TorchScript are not the user's
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.simplefilter("ignore", FutureWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        if fmt == "torchscript":
            got, back = _write_torchscript(model, args, out, meta)
        else:
            got, back = _write_onnx(model, args, out, meta, meta["inputs"])
    diff = float(np.abs(got - ref).max())
    return {"path": out, "format": fmt, "max_abs_diff": diff, "on": where, "metadata": back}


def full_error() -> bool:
    """``TRAV_FULL_ERROR=1`` (or ``HYDRA_FULL_ERROR=1``, as for ``trav.run``): keep tracebacks."""
    import os

    return os.environ.get("TRAV_FULL_ERROR", os.environ.get("HYDRA_FULL_ERROR", "0")) == "1"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m trav.tools.export", description=__doc__.split("\n")[0])
    p.add_argument("checkpoint", help="a checkpoint written by stages=[train]")
    p.add_argument("out", help="the file to write (.pt for torchscript, .onnx for onnx)")
    p.add_argument("--format", choices=FORMATS, default="torchscript")
    p.add_argument("--config", default=None, help="the run's config.yaml (default: beside the checkpoint's run)")
    p.add_argument("--split", default="test", help="split of the frame to compare on")
    p.add_argument("--tol", type=float, default=1e-4, help="largest allowed |exported - eager| (fp32)")
    return p


def main(argv: Seq[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    try:
        r = export(a.checkpoint, a.out, a.format, config=a.config, split=a.split)
    except TravError as e:  # the user's file or argument: one line (TRAV_FULL_ERROR=1: traceback)
        if full_error():
            raise
        print(f"trav: error: {one_line(str(e))}", file=sys.stderr)
        return 1
    m = r["metadata"]
    print(f"wrote {r['path']} ({r['format']}): {m['model']}, inputs {m['inputs']} at {m['input_size'][0]}x"
          f"{m['input_size'][1]} (W x H), output logits")
    if m.get("threshold_source") == "default":
        print(f"threshold {m['threshold']:g} in the metadata is the default: the checkpoint has no eval "
              "threshold (run stages=[eval] on it to store the best-F1 one)")
    else:
        print(f"threshold {m['threshold']:.4g} in the metadata: the eval stage's best-F1 threshold")
    print(f"max |exported - eager| = {r['max_abs_diff']:.3g} on {r['on']}")
    if r["max_abs_diff"] >= a.tol:
        print(f"export: difference {r['max_abs_diff']:.3g} is not below --tol {a.tol:g}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
