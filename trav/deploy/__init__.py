"""The last mile to the robot: run a trained network on frames as the robot has them
(:mod:`trav.deploy.predictor`), fuse its per-point output with geometry into a robot-centric
traversability elevation map (:mod:`trav.deploy.mapping`), fine-tune it online on the
drive's own labels (:mod:`trav.deploy.online`, :mod:`trav.deploy.stream`), and export the
network.

The shared output type is :class:`trav.deploy.prediction.Prediction`.
"""

from trav.deploy.prediction import Prediction

__all__ = ["Prediction"]
