"""trav: self-supervised traversability labeling and estimation for camera + LiDAR robots.

Importing ``trav`` is cheap (no torch): every plugin (datasets, labelers, models, ...) is
registered by name in :mod:`trav.registry`, and its module is imported when it is first built.
"""

__version__ = "0.1.0"
