"""Pipeline stages run by ``trav.run`` in the order ``cfg.stages`` names them.

A stage is ``fn(ctx: RunContext) -> dict[str, float]`` returning flat metrics
(``"<stage>/<name>"``). Stages land with their issues; only real ones are listed here.
"""

from trav.stages.adapt import run_adapt
from trav.stages.build_map import run_map
from trav.stages.context import RunContext
from trav.stages.evaluate import run_eval
from trav.stages.inspect import run_inspect
from trav.stages.label import run_label
from trav.stages.predict import run_predict
from trav.stages.train import run_train

STAGES = {
    "inspect": run_inspect,
    "map": run_map,  # after predict or running the predictor itself (trav/stages/build_map.py)
    "label": run_label,
    "train": run_train,
    "eval": run_eval,
    "predict": run_predict,
    "adapt": run_adapt,  # learn while driving: a drive replayed in simulated real time (trav/stages/adapt.py)
}

__all__ = ["STAGES", "RunContext"]
