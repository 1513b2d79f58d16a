"""The dataset-adapter contract: a root folder -> named sequences and splits."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from collections.abc import Sequence as Seq

from trav.data import Sequence
from trav.errors import DataNotFoundError

SPLITS = ("train", "val", "test", "all")


class Dataset(ABC):
    """Base of every registered dataset adapter.

    Args:
        root: the dataset's root folder, laid out as the source publishes it.
        split: split name -> sequence (folder) names, e.g. the paper's
            ``{train: [...], test: [...]}``; ``val`` defaults to ``train``.
        sequences: if given, every split resolves to exactly these sequences
            (``dataset.sequences=[...]`` on the command line).
    """

    def __init__(
        self,
        *,
        root: str,
        split: Mapping[str, Seq[str]] | None = None,
        sequences: Seq[str] | None = None,
    ):
        self.root = str(root)
        self.split = {k: [self.canonical_name(s) for s in v] for k, v in (split or {}).items()}
        self.sequences_override = [self.canonical_name(s) for s in sequences] if sequences else None

    def canonical_name(self, name) -> str:
        """The sequence folder name for a name as a user writes it (adapters whose folders
        are numbered turn ``1`` into their own spelling, e.g. ``"00001"``)."""
        return str(name)

    @abstractmethod
    def available_sequences(self) -> list[str]:
        """Names of the sequences present under ``root``."""

    @abstractmethod
    def load_sequence(self, name: str) -> Sequence:
        """Read a sequence's index, calibration and poses (not its images)."""

    def sequence_names(self, split: str = "all") -> list[str]:
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; valid: {', '.join(SPLITS)}")
        if self.sequences_override is not None:
            return list(self.sequences_override)
        if split == "all":
            return self.available_sequences()
        if split == "val" and "val" not in self.split:
            split = "train"
        if split not in self.split:
            raise ValueError(
                f"dataset at {self.root} defines no {split!r} split (has: {sorted(self.split)}); "
                "set dataset.split or dataset.sequences"
            )
        return list(self.split[split])

    def sequences(self, split: str = "all") -> list[Sequence]:
        names = self.sequence_names(split)
        present = set(self.available_sequences())
        missing = [n for n in names if n not in present]
        if missing:
            raise DataNotFoundError(
                f"sequences {missing} not found under {self.root}; present: {sorted(present) or 'none'}"
            )
        return [self.load_sequence(n) for n in names]
