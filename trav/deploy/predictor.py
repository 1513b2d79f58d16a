"""The trained network on frames as the robot has them.

    predictor = Predictor.from_checkpoint("outputs/.../checkpoints/last.ckpt")
    pred = predictor(image, points, calib)        # RGB uint8 (H, W, 3), raw (N, 4) scan, Calib
    pred.prob        # (H, W) float32 traversability at the camera's resolution
    pred.point_prob  # (N,) float32 per scan row, NaN where the point is not seen by the camera

The predictor owns every resize and normalisation: it builds the network's inputs with
:func:`trav.datasets.inputs.frame_inputs` / :func:`~trav.datasets.inputs.normalise_image`,
the functions the training data goes through, at the training size recorded in the
checkpoint, and resizes the probability back to the camera's resolution. Its staging arrays
and device tensors are allocated on the first frame (and again only when the camera's
resolution changes), so a stream of frames reuses them; each frame's returned ``prob`` and
``point_prob`` are new arrays (the caller may keep them).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

from trav.data import Calib, Frame, Sequence
from trav.datasets.inputs import frame_inputs, normalise_image
from trav.deploy.checkpoint import load_network
from trav.deploy.prediction import Prediction

log = logging.getLogger("trav.deploy")

PRECISIONS = {"32": None, "16-mixed": torch.float16, "bf16-mixed": torch.bfloat16}


def resolve_device(device: str | torch.device) -> torch.device:
    """``"auto"``: CUDA where available, else CPU; anything else as ``torch.device``."""
    if str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


class Predictor:
    """Per-frame traversability from a trained network.

    Args:
        model: a registered trav network (``(image, lidar) -> logits (B, 1, H, W)``).
        image_size: the network's input size ``(W, H)`` (its training resolution).
        threshold: the decision threshold handed on in :class:`Prediction` (default 0.5).
        device: ``"auto"``, ``"cpu"``, ``"cuda"``, ``"cuda:1"``...
        precision: ``"32"``, ``"16-mixed"`` or ``"bf16-mixed"`` (autocast, as Lightning names it).

    Use :meth:`from_checkpoint` to load a checkpoint written by ``stages=[train]``.
    """

    def __init__(self, model: nn.Module, image_size: tuple[int, int], *, threshold: float = 0.5,
                 device: str | torch.device = "auto", precision: str = "32"):
        from trav.models.image_encoder import image_normalization

        if str(precision) not in PRECISIONS:
            raise ValueError(f"precision must be one of {sorted(PRECISIONS)}, got {precision!r}")
        self.device = resolve_device(device)
        self.precision = str(precision)
        self.model = model.to(self.device).eval()
        self.size = (int(image_size[0]), int(image_size[1]))
        self.threshold = float(threshold)
        self.uses_lidar = bool(getattr(model, "uses_lidar", False))
        mean, std = image_normalization(model.image_encoder.backbone_name)
        self.mean = np.asarray(mean, np.float32).reshape(3, 1, 1)
        self.std = np.asarray(std, np.float32).reshape(3, 1, 1)
        self._calib: tuple[Calib, Calib] | None = None  # (camera calib, scaled to self.size)
        self._buf: dict[str, np.ndarray | torch.Tensor] = {}
        self._warned_aspect: set[tuple[int, int]] = set()  # camera sizes already warned about

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str | torch.device = "auto",
                        precision: str = "32", *, threshold: float | None = None,
                        image_size: tuple[int, int] | None = None,
                        lidar_backend: str | None = None, source: str | None = None) -> Predictor:
        """Load any trav checkpoint (``weights_only``; the network's config comes from its
        hyper-parameters, no Hydra config needed).

        ``threshold``: overrides the best-F1 threshold the eval stage stored in the checkpoint
        (0.5 where it stored none). ``image_size``: only for checkpoints that record no
        training size. ``lidar_backend``: override the LiDAR encoder's backend. ``source``: the
        setting that names the path, for the errors' hints (default ``predict.checkpoint=PATH``).
        Raises :class:`~trav.deploy.checkpoint.CheckpointError` (its ``CheckpointNotFoundError``
        is also a ``FileNotFoundError``).
        """
        from trav.deploy.checkpoint import DEFAULT_SOURCE

        net = load_network(path, image_size=image_size, lidar_backend=lidar_backend,
                           source=source or DEFAULT_SOURCE)
        thr = threshold if threshold is not None else (net.threshold if net.threshold is not None else 0.5)
        return cls(net.model, net.image_size, threshold=thr, device=device, precision=precision)

    # -- buffers -----------------------------------------------------------------------------
    def _buffers(self, calib: Calib) -> tuple[Calib, dict]:
        """The scaled calibration and the reused arrays, (re)made when the camera changes."""
        if self._calib is None or self._calib[0] is not calib:
            W0, H0 = calib.image_size
            W, H = self.size
            self._calib = (calib, calib.scaled(W / W0, H / H0))
            aspect = (W0 / H0) / (W / H)
            if abs(aspect - 1.0) > 0.01 and (W0, H0) not in self._warned_aspect:
                self._warned_aspect.add((W0, H0))
                log.warning("camera %dx%d (aspect %.3f) is resized to the network's %dx%d (aspect %.3f): "
                            "the image is squashed %.0f%% %s; train at this camera's aspect ratio "
                            "(train.image_size) for the best result", W0, H0, W0 / H0, W, H, W / H,
                            100 * abs(aspect - 1.0), "horizontally" if aspect > 1 else "vertically")
        if not self._buf:
            W, H = self.size
            pin = self.device.type == "cuda"
            host = {n: torch.empty(shape, dtype=torch.float32).pin_memory() if pin
                    else torch.empty(shape, dtype=torch.float32)
                    for n, shape in (("image", (3, H, W)), ("lidar", (5, H, W)), ("prob", (H, W)))}
            self._buf = {
                "small": np.empty((H, W, 3), np.uint8),
                **{f"host_{n}": t for n, t in host.items()},
                "image": torch.empty((1, 3, H, W), device=self.device),
                "lidar": torch.empty((1, 5, H, W), device=self.device),
            }
        return self._calib[1], self._buf

    # -- one frame ---------------------------------------------------------------------------
    def check(self, image: np.ndarray, points: np.ndarray, calib: Calib) -> None:
        """Raise ``ValueError`` (one line) unless the frame has the shapes the predictor takes."""
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"image must be (H, W, 3) uint8 RGB, got {image.shape} {image.dtype}")
        if image.shape[1::-1] != tuple(calib.image_size):
            raise ValueError(f"image is {image.shape[1]}x{image.shape[0]} but its calib says "
                             f"image_size {list(calib.image_size)}; pass the calib of this camera "
                             "at this resolution (Calib.scaled for a resized image)")
        if points.ndim != 2 or points.shape[1] < 3:
            raise ValueError(f"points must be the raw (N, 4) scan, got shape {points.shape}")

    @torch.inference_mode()
    def __call__(self, image: np.ndarray, points: np.ndarray, calib: Calib) -> Prediction:
        """One frame -> :class:`Prediction`.

        Args:
            image: (H, W, 3) uint8 RGB at the camera's resolution (``calib.image_size``).
            points: (N, 4) float32 raw scan in the LiDAR frame; rows with NaN / inf are
                dropped (their ``point_prob`` is NaN).
            calib: the camera's :class:`Calib` at its own resolution.
        """
        model = self.model  # read once: a hand-over meanwhile (OnlineLearner) is not seen half-way
        image, points = np.asarray(image), np.asarray(points)
        self.check(image, points, calib)
        scaled, buf = self._buffers(calib)
        finite = np.isfinite(points).all(axis=1)
        kept = np.flatnonzero(finite)
        pts = points if len(kept) == len(points) else points[kept]
        inp = frame_inputs(image, pts, calib, self.size, image_out=buf["small"],
                           lidar_out=buf["host_lidar"].numpy(), scaled_calib=scaled)
        normalise_image(inp.image, self.mean, self.std, out=buf["host_image"].numpy())
        nb = self.device.type == "cuda"
        buf["image"][0].copy_(buf["host_image"], non_blocking=nb)
        lidar = None
        if self.uses_lidar:
            buf["lidar"][0].copy_(buf["host_lidar"], non_blocking=nb)
            lidar = buf["lidar"]
        logits = self.forward(buf["image"], lidar, model)
        buf["host_prob"].copy_(torch.sigmoid(logits[0, 0].float()))
        if nb:
            torch.cuda.current_stream(self.device).synchronize()
        prob_small = buf["host_prob"].numpy()
        W0, H0 = calib.image_size
        prob = cv2.resize(prob_small, (W0, H0), interpolation=cv2.INTER_LINEAR)
        # per point: the network-resolution probability at the pixel whose LiDAR input the
        # point wrote or shared (occlusion-aware: a point hidden behind a nearer one gets NaN)
        point_prob = np.full(len(points), np.nan, np.float32)
        vis = np.flatnonzero(inp.projection.valid)
        if len(vis):
            pix = np.rint(inp.projection.uv[vis]).astype(np.int64)  # valid: finite, in the image
            point_prob[kept[vis]] = prob_small[pix[:, 1], pix[:, 0]]
        return Prediction(prob=prob, point_prob=point_prob, threshold=self.threshold,
                          points_in_view=int(len(vis)), weights=int(getattr(model, "weight_version", 0)))

    def forward(self, image: torch.Tensor, lidar: torch.Tensor | None, model: nn.Module | None = None) -> torch.Tensor:
        """The network (``model``, default :attr:`model`) alone on prepared inputs ((1, 3, H, W),
        (1, 5, H, W) or None) -> logits, under the predictor's precision."""
        dtype = PRECISIONS[self.precision]
        with torch.autocast(self.device.type, dtype=dtype, enabled=dtype is not None):
            return (self.model if model is None else model)(image, lidar)

    def predict_frame(self, frame: Frame) -> Prediction:
        """:meth:`__call__` on a :class:`Frame`."""
        return self(frame.image, frame.points, frame.calib)

    def stream(self, sequence: Sequence, *, frames: bool = False) -> Iterator:
        """Predictions for a :class:`Sequence`'s frames in order (loaded one at a time); with
        ``frames=True`` yields ``(Frame, Prediction)`` pairs (the map needs the pose)."""
        for frame in sequence:
            pred = self.predict_frame(frame)
            yield (frame, pred) if frames else pred
