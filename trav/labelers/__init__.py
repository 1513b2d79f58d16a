"""Automatic traversability labelers, registered by name in ``trav.registry.LABELERS``:
``ours`` (the paper's pipeline), ``evaa`` and ``ralcf`` (the baselines of Table I),
``footprint`` (FtFoot's labels, for Table II). Each module is imported when first built."""

from trav.labelers.base import Labeler, LabelResult, SkipFrame

__all__ = ["LabelResult", "Labeler", "SkipFrame"]
