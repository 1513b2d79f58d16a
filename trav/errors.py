"""trav's own errors: the user's data, config or weights are wrong, and the message says how.

Each message is one line naming the file or config key, the problem and the fix. The command
line (:func:`trav.run.cli`) prints such an error as that one line and exits with status 1;
``HYDRA_FULL_ERROR=1`` shows the traceback. Any other exception is a bug and keeps its
traceback. This module imports nothing, so every part of trav (and the CLI's error path) can
use it without importing torch.
"""

from __future__ import annotations


class TravError(Exception):
    """Base of the errors a user fixes (data, config, weights); the message is one line."""


class ConfigError(TravError, ValueError):
    """A config value or key is wrong; the message names the key and the closest valid one."""


class DataError(TravError, ValueError):
    """A data file is missing, unreadable or malformed. The message names the file."""


class DataNotFoundError(DataError, FileNotFoundError):
    """A dataset root, sequence or file that the config points at does not exist."""


class MissingWeightsError(TravError, FileNotFoundError):
    """A weights file named in the config does not exist (message is one line)."""


def one_line(message: str) -> str:
    """``message`` folded to one line (newlines and their indentation become ``"; "``)."""
    parts = [p.strip() for p in str(message).splitlines()]
    return "; ".join(p for p in parts if p)
