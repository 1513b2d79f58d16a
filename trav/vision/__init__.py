"""Vision backends: promptable segmenters (``SEGMENTERS``) and dense feature backbones
(``FEATURES``), registered by name in :mod:`trav.registry` and imported when first built.

Contracts: :mod:`trav.vision.base`. Segmenters: ``sam`` (:mod:`trav.vision.sam`), ``opencv``
(weight-free stand-in for SAM, :mod:`trav.vision.weightfree`). Features: ``effnet_lite0``
(offline default, packaged weights) and ``dinov2`` (:mod:`trav.vision.features`). Weights are
never downloaded: :mod:`trav.vision.weights`.
"""

from trav.errors import MissingWeightsError  # noqa: F401
from trav.vision.base import (  # noqa: F401
    Candidates,
    FeatureBackbone,
    PromptableSegmenter,
    resolve_device,
    upsample_to,
)
