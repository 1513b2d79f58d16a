"""The network's inputs from one frame: the one function training and deployment share.

:func:`frame_inputs` resizes the camera image to the network's size and rasterises the scan
on the camera plane of the resized image; :func:`normalise_image` turns the resized RGB into
the encoder's normalised tensor layout. :class:`trav.datasets.datamodule.LabelledFrames`
(training, evaluation) and :class:`trav.deploy.predictor.Predictor` (the robot) both call
them, so a deployed network sees exactly what it was trained on. Both accept output buffers
so that a streaming caller allocates its arrays once.
"""

from __future__ import annotations

from collections.abc import Sequence as Seq
from dataclasses import dataclass

import cv2
import numpy as np

from trav.data import Calib
from trav.geometry.camera_plane import camera_plane_projection
from trav.geometry.projection import Projection


@dataclass
class FrameInputs:
    """What :func:`frame_inputs` returns.

    Attributes:
        image: (H, W, 3) uint8 RGB resized to the network's size ``(W, H)``.
        lidar: (5, H, W) float32 ``x, y, z, r, d`` camera-plane LiDAR input (LiDAR frame,
            metres; zero where no point lands).
        projection: the scan's :class:`~trav.geometry.projection.Projection` into the
            resized image (``valid``: visible there, after the occlusion test).
        calib: the calibration of the resized image.
    """

    image: np.ndarray
    lidar: np.ndarray
    projection: Projection
    calib: Calib


def frame_inputs(image: np.ndarray, points: np.ndarray, calib: Calib, size: Seq[int], *,
                 image_out: np.ndarray | None = None, lidar_out: np.ndarray | None = None,
                 scaled_calib: Calib | None = None) -> FrameInputs:
    """Resize one frame to the network's size and build its camera-plane LiDAR input.

    Args:
        image: (H0, W0, 3) uint8 RGB at the camera's resolution ``calib.image_size``.
        points: (N, 4) float32 raw scan (LiDAR frame); non-finite rows never project.
        calib: the camera's calibration at its own resolution.
        size: the network's input size ``(W, H)``.
        image_out, lidar_out: optional (H, W, 3) uint8 and (5, H, W) float32 buffers to fill.
        scaled_calib: ``calib`` already scaled to ``size`` (a streaming caller caches it).

    Image: ``cv2.INTER_AREA`` (the anti-aliased downscale); LiDAR: the occlusion-aware
    rasterisation of :func:`~trav.geometry.camera_plane.lidar_camera_plane` at the resized
    calibration (``K`` scaled by ``W/W0``, ``H/H0``).
    """
    W0, H0 = calib.image_size
    W, H = int(size[0]), int(size[1])
    if scaled_calib is None:
        scaled_calib = calib.scaled(W / W0, H / H0)
    if image_out is None:
        small = cv2.resize(image, (W, H), interpolation=cv2.INTER_AREA)
    else:
        small = cv2.resize(image, (W, H), dst=image_out, interpolation=cv2.INTER_AREA)
    lidar, proj = camera_plane_projection(points, scaled_calib, occlusion=True, out=lidar_out)
    return FrameInputs(small, lidar, proj, scaled_calib)


def normalise_image(image: np.ndarray, mean: np.ndarray, std: np.ndarray,
                    out: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> (3, H, W) float32 ``(image / 255 - mean) / std``.

    ``mean``, ``std``: (3, 1, 1) float32 (:func:`trav.models.image_encoder.image_normalization`).
    ``out``: optional (3, H, W) float32 buffer (C-contiguous) to fill.
    """
    chw = image.transpose(2, 0, 1)
    if out is None:
        out = np.empty(chw.shape, np.float32)
    np.copyto(out, chw, casting="unsafe")  # uint8 -> float32, exact
    out /= 255.0
    out -= mean
    out /= std
    return out
