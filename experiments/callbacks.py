"""Hydra callback: every multirun ends with the paper's tables in its sweep dir.

Registered in ``conf/config.yaml`` (``hydra.callbacks.tables``), so
``python -m trav.run -m labeler=evaa,ralcf,ours stages=[label]`` leaves
``<sweep dir>/table_labeling.md`` (and ``table_estimation.md`` and ``table_classes.md`` when
the runs evaluated a network; rows of several seeds, ``table.seeds=N``, as mean ± std). Hydra builds callbacks for single runs too: this module imports only Hydra, and
the table code only at the end of a multirun.
"""

from __future__ import annotations

import logging
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

log = logging.getLogger("experiments.callbacks")


class TablesCallback(Callback):
    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from experiments.tables import NoRunsError, write_tables

        sweep_dir = str(config.hydra.sweep.dir)
        try:
            written = write_tables(sweep_dir)
        except NoRunsError as e:  # the sweep's own errors were reported already; say why no table
            log.warning("no tables for %s: %s", sweep_dir, e)
            return
        log.info("tables: %s", ", ".join(str(p) for p in written.values()))
