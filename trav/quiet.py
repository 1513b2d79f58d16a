"""Silence third-party messages that are not the user's business on every run.

* Lightning's "Tip: ... try installing litlogger" advert (once per Trainer, i.e. twice a run);
* Lightning's "You defined a ``validation_step`` but have no ``val_dataloader``" (trav's
  module validates only when a datamodule gives a val split; training without one is normal);
* torch's ``LeafSpec`` deprecation ``FutureWarning`` (raised inside Lightning, not trav);
* Lightning's "Loading ``train_dataloader`` to estimate number of stepping batches";
* the second copy of every Lightning message: ``import lightning`` adds its own console
  handler although Hydra's root handler prints the same records
  (:func:`single_lightning_console`, called once Lightning is imported).

Everything else (GPU availability, model summary, real warnings) still shows. Imports neither
torch nor Lightning: the filters match by logger name and message text.
"""

from __future__ import annotations

import logging
import warnings

#: (logger name, text) pairs of log records to drop
DROPPED_RECORDS = (
    ("lightning.pytorch.utilities.rank_zero", "litlogger"),
    ("lightning.pytorch.utilities.rank_zero", "to estimate number of stepping batches"),
)
#: (message regex, category name) of warnings to ignore
IGNORED_WARNINGS = (
    (r".*LeafSpec.*is deprecated", FutureWarning),
    (r"You defined a `validation_step` but have no `val_dataloader`", Warning),
)


class _DropText(logging.Filter):
    def __init__(self, text: str):
        super().__init__()
        self.text = text

    def filter(self, record: logging.LogRecord) -> bool:
        return self.text not in record.getMessage()


def quiet_third_party() -> None:
    """Install the filters (idempotent; call once per process before the Trainer is built)."""
    for name, text in DROPPED_RECORDS:
        logger = logging.getLogger(name)
        if not any(isinstance(f, _DropText) and f.text == text for f in logger.filters):
            logger.addFilter(_DropText(text))
    for message, category in IGNORED_WARNINGS:
        warnings.filterwarnings("ignore", message=message, category=category)


def single_lightning_console() -> None:
    """Drop the console handler ``import lightning`` adds to the ``lightning`` logger when the
    root logger (Hydra's) already prints its records, so each message shows once."""
    root = logging.getLogger()
    if not root.handlers:
        return
    lightning = logging.getLogger("lightning")
    for h in list(lightning.handlers):
        if type(h) is logging.StreamHandler:
            lightning.removeHandler(h)
