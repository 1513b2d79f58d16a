"""The label store: one ``.npz`` per frame, atomic writes, resumable, shardable.

Layout (``<labels_dir>/<dataset>-<labeler>-<hash>/``)::

    config.json            the labeler and dataset config the hash was made from
    frames/<key>.npz       dense (H,W) uint8, sparse_uv (M,2) float32, sparse_labels (M,) uint8,
                           and the labeler's small debug arrays (prompts, chosen index, ...)
    skipped/<key>.txt      the reason a frame could not be labelled
    manifest.json          summary rebuilt from the two folders after each run

Every file is written to a temporary name and renamed, so a killed run leaves either the
whole file or nothing; a rerun skips frames that have a file in either folder.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import numpy as np

from trav.errors import DataNotFoundError
from trav.io import atomic_write_bytes, atomic_write_text
from trav.labelers.base import LabelResult

# debug arrays larger than this many elements are not stored (candidate masks stay in figures)
MAX_DEBUG_ELEMENTS = 20_000


def config_hash(*parts: dict) -> str:
    """A short stable hash of JSON-able config dicts (key order does not matter)."""
    blob = json.dumps(parts, sort_keys=True, default=str).encode()
    return hashlib.sha1(blob).hexdigest()[:12]


class LabelStore:
    """Reads and writes one labeler's labels for one dataset configuration."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        (self.root / "frames").mkdir(parents=True, exist_ok=True)
        (self.root / "skipped").mkdir(parents=True, exist_ok=True)

    @classmethod
    def for_config(cls, labels_dir: str | Path, dataset_cfg: dict, labeler_cfg: dict, extra: dict | None = None) -> LabelStore:
        """The store keyed by a hash of the labeler config (with its backends) and dataset."""
        h = config_hash(dataset_cfg, labeler_cfg, extra or {})
        name = f"{dataset_cfg.get('name', 'dataset')}-{labeler_cfg.get('name', 'labeler')}-{h}"
        store = cls(Path(labels_dir) / name)
        cfg_file = store.root / "config.json"
        if not cfg_file.is_file():
            atomic_write_text(cfg_file, json.dumps({"dataset": dataset_cfg, "labeler": labeler_cfg, **(extra or {})}, indent=2, default=str))
        return store

    def frame_path(self, key: str) -> Path:
        return self.root / "frames" / f"{key}.npz"

    def skip_path(self, key: str) -> Path:
        return self.root / "skipped" / f"{key}.txt"

    def status(self, key: str) -> str | None:
        """``"ok"``, ``"skipped"`` or ``None`` (not done yet)."""
        if self.frame_path(key).is_file():
            return "ok"
        if self.skip_path(key).is_file():
            return "skipped"
        return None

    def save(self, key: str, result: LabelResult) -> None:
        arrays = {"dense": result.dense, "sparse_uv": result.sparse_uv, "sparse_labels": result.sparse_labels}
        for name, arr in result.debug.items():
            a = np.asarray(arr)
            if a.size <= MAX_DEBUG_ELEMENTS and a.dtype != object:
                arrays[f"debug_{name}"] = a
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(self.frame_path(key), buf.getvalue())
        self.skip_path(key).unlink(missing_ok=True)

    def skip(self, key: str, reason: str) -> None:
        atomic_write_text(self.skip_path(key), reason.strip() + "\n")

    def load(self, key: str) -> LabelResult:
        path = self.frame_path(key)
        if not path.is_file():
            raise DataNotFoundError(f"{path}: no label for frame {key} (run stages=[label] first)")
        with np.load(path) as z:
            debug = {k[len("debug_"):]: z[k] for k in z.files if k.startswith("debug_")}
            return LabelResult(z["dense"], z["sparse_uv"], z["sparse_labels"], debug)

    def skipped(self) -> dict[str, str]:
        return {p.stem: p.read_text().strip() for p in sorted((self.root / "skipped").glob("*.txt"))}

    def labelled(self) -> list[str]:
        return sorted(p.stem for p in (self.root / "frames").glob("*.npz"))

    def write_manifest(self) -> dict:
        skipped = self.skipped()
        reasons: dict[str, int] = {}
        for r in skipped.values():
            reasons[r] = reasons.get(r, 0) + 1
        manifest = {"labelled": len(self.labelled()), "skipped": skipped, "skip_reasons": reasons}
        atomic_write_text(self.root / "manifest.json", json.dumps(manifest, indent=2))
        return manifest
