"""Networks (registered in :data:`trav.registry.MODELS`) and the LightningModule.

The registry names ``dual_stream`` and ``image_only`` (:mod:`trav.models.nets`), and Table II's
baselines ``ftfoot`` and ``vstrong`` (:mod:`trav.models.baselines`).
"""

from trav.models.image_encoder import ImageEncoder, image_normalization
from trav.models.lidar_encoder import LidarEncoder
from trav.models.nets import DualStreamNet, ImageOnlyNet
from trav.models.pretrained import load_timm_weights

__all__ = [
    "DualStreamNet",
    "ImageEncoder",
    "ImageOnlyNet",
    "LidarEncoder",
    "image_normalization",
    "load_timm_weights",
]
