"""Losses (registered by name in :data:`trav.registry.LOSSES`): ``refined`` (the paper's) and
``lovasz_dense`` (the ``wo_refined_loss`` ablation), and Table II's baselines ``evaa``, ``ftfoot``,
``vstrong`` (:mod:`trav.losses.baselines`). Each is ``loss(logits, batch) ->
(total, {name: value})``."""

from trav.losses.lovasz import lovasz_grad, lovasz_hinge, lovasz_hinge_flat
from trav.losses.refined import LovaszDenseLoss, RefinedLoss, mask_conflicts, sparse_bce

__all__ = [
    "LovaszDenseLoss",
    "RefinedLoss",
    "lovasz_grad",
    "lovasz_hinge",
    "lovasz_hinge_flat",
    "mask_conflicts",
    "sparse_bce",
]
