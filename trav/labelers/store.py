"""The label store: one ``.npz`` per frame, atomic writes, resumable, shardable.

Layout (``<labels_dir>/<dataset>-<labeler>-<hash>/``)::

    config.json            the labeler and dataset config the hash was made from
    frames/<key>.npz       dense (H,W) uint8, sparse_uv (M,2) float32, sparse_labels (M,) uint8,
                           input_fingerprint () str, and the labeler's small debug arrays
                           (prompts, chosen index, ...)
    skipped/<key>.txt      the reason a frame could not be labelled (first line), then
                           ``inputs: <fingerprint>``
    manifest.json          summary rebuilt from the two folders every few frames and at the end

The folder name hashes the settings that change labels; each frame's file also records the
fingerprint of its input files (:meth:`trav.data.Sequence.fingerprint`: sizes, mtimes, ctimes
and inodes of image, scan, calibration, frame list, poses), so an edited poses.txt or a
replaced scan (also one that keeps its size and mtime, as ``cp -p`` makes it) makes the
frame's label stale and it is relabelled. The folder name includes ``dataset.root`` (an
absolute path): a moved dataset gets a new store, and the first run says so, naming the old
store. :meth:`LabelStore.status` opens each ``.npz``'s
index, so a partial or corrupt file counts as "not done", never as "ok".

Every file is written to a temporary name, fsync'ed and renamed, so a killed run leaves either
the whole file or nothing (plus a ``.tmp`` that the next run removes); a rerun skips frames
whose file in either folder is whole and matches the inputs.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import zipfile
from pathlib import Path

import numpy as np

from trav.errors import DataNotFoundError
from trav.io import DataError, atomic_write_bytes, atomic_write_text, remove_stale_tmp
from trav.labelers.base import LabelResult

# what a label file must hold to count as a label
LABEL_ARRAYS = ("dense", "sparse_uv", "sparse_labels")
FINGERPRINT = "input_fingerprint"
# a skip reason starting with this is a bad input file (the rest names the file)
DATA_ERROR = "data error"

log = logging.getLogger("trav.labelers.store")

# debug arrays larger than this many elements are not stored (candidate masks stay in figures)
MAX_DEBUG_ELEMENTS = 20_000


def _same_but_root(labels_dir: Path, name: str, record: dict) -> tuple[Path, int, str] | None:
    """Another store in ``labels_dir`` whose config differs from ``record`` only in
    ``dataset.root``: ``(its folder, its label count, its root)``, the one with most labels."""
    best = None
    for cfg_file in labels_dir.glob("*/config.json"):
        if cfg_file.parent.name == name:
            continue
        try:
            other = json.loads(cfg_file.read_text())
        except (OSError, ValueError):
            continue
        a, b = dict(other.get("dataset") or {}), dict(record.get("dataset") or {})
        if a.pop("root", None) == b.pop("root", None) or a != b:
            continue
        if {k: v for k, v in other.items() if k != "dataset"} != {k: v for k, v in record.items() if k != "dataset"}:
            continue
        n = sum(1 for _ in (cfg_file.parent / "frames").glob("*.npz"))
        if best is None or n > best[1]:
            best = (cfg_file.parent, n, str(other["dataset"].get("root")))
    return best


def config_hash(*parts: dict) -> str:
    """A short stable hash of JSON-able config dicts (key order does not matter)."""
    blob = json.dumps(parts, sort_keys=True, default=str).encode()
    return hashlib.sha1(blob).hexdigest()[:12]


class LabelStore:
    """Reads and writes one labeler's labels for one dataset configuration."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        for sub in ("frames", "skipped"):
            (self.root / sub).mkdir(parents=True, exist_ok=True)
            remove_stale_tmp(self.root / sub)
        remove_stale_tmp(self.root)

    @classmethod
    def for_config(cls, labels_dir: str | Path, dataset_cfg: dict, labeler_cfg: dict, extra: dict | None = None) -> LabelStore:
        """The store keyed by a hash of the labeler config (with its backends) and dataset."""
        h = config_hash(dataset_cfg, labeler_cfg, extra or {})
        name = f"{dataset_cfg.get('name', 'dataset')}-{labeler_cfg.get('name', 'labeler')}-{h}"
        new = not (Path(labels_dir) / name / "config.json").is_file()
        store = cls(Path(labels_dir) / name)
        cfg_file = store.root / "config.json"
        if new:
            record = {"dataset": dataset_cfg, "labeler": labeler_cfg, **(extra or {})}
            atomic_write_text(cfg_file, json.dumps(record, indent=2, default=str))
            log.info("label store %s is new: no labels made with these settings yet (the store is "
                     "keyed on the labeler's and the dataset's settings)", store.root)
            moved = _same_but_root(Path(labels_dir), name, json.loads(json.dumps(record, default=str)))
            if moved is not None:
                log.warning("label store %s is new because dataset.root changed: %s holds %d labels of "
                            "the same drive and labeler at dataset.root=%s. Labels are keyed on the "
                            "root's absolute path, so a moved dataset is labelled again; to keep "
                            "the old labels, use the old path (a symlink there works)", store.root.name,
                            moved[0].name, moved[1], moved[2])
        return store

    def frame_path(self, key: str) -> Path:
        return self.root / "frames" / f"{key}.npz"

    def skip_path(self, key: str) -> Path:
        return self.root / "skipped" / f"{key}.txt"

    def status(self, key: str, fingerprint: str | None = None) -> str | None:
        """``"ok"``, ``"skipped"`` or ``None`` (not done, corrupt, or stale).

        A label file counts as ``"ok"`` only when its zip index opens and lists the label
        arrays; with ``fingerprint`` (the frame's :meth:`~trav.data.Sequence.fingerprint`)
        the file or skip record must also have been made from the same inputs."""
        path = self.frame_path(key)
        if path.is_file():
            try:
                with zipfile.ZipFile(path) as z:
                    names = set(z.namelist())
                    if not all(f"{a}.npy" in names for a in LABEL_ARRAYS):
                        return None
                    if fingerprint is None:
                        return "ok"
                    if f"{FINGERPRINT}.npy" not in names:
                        return None
                with np.load(path) as npz:
                    return "ok" if str(npz[FINGERPRINT]) == fingerprint else None
            except (zipfile.BadZipFile, OSError, ValueError, EOFError):
                return None
        skip = self.skip_path(key)
        if skip.is_file():
            if fingerprint is None:
                return "skipped"
            lines = skip.read_text().splitlines()
            return "skipped" if f"inputs: {fingerprint}" in lines[1:] else None
        return None

    def save(self, key: str, result: LabelResult, fingerprint: str | None = None) -> None:
        """Write frame ``key``'s label (replacing a skip record), tagged with ``fingerprint``."""
        arrays = {"dense": result.dense, "sparse_uv": result.sparse_uv, "sparse_labels": result.sparse_labels}
        if fingerprint is not None:
            arrays[FINGERPRINT] = np.array(fingerprint)
        for name, arr in result.debug.items():
            a = np.asarray(arr)
            if a.size <= MAX_DEBUG_ELEMENTS and a.dtype != object:
                arrays[f"debug_{name}"] = a
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(self.frame_path(key), buf.getvalue())
        self.skip_path(key).unlink(missing_ok=True)

    def skip(self, key: str, reason: str, fingerprint: str | None = None) -> None:
        """Record why frame ``key`` has no label; an older label of the frame is removed (a
        relabel with ``label.overwrite=true`` that now skips must not leave it behind)."""
        reason = " ".join(reason.split())  # one line
        text = reason + "\n" + (f"inputs: {fingerprint}\n" if fingerprint is not None else "")
        atomic_write_text(self.skip_path(key), text)
        self.frame_path(key).unlink(missing_ok=True)

    def load(self, key: str) -> LabelResult:
        """Frame ``key``'s label; :class:`~trav.io.DataError` naming the file if it is corrupt."""
        path = self.frame_path(key)
        if not path.is_file():
            raise DataNotFoundError(f"{path}: no label for frame {key} (run stages=[label] first)")
        try:
            with np.load(path) as z:
                debug = {k[len("debug_"):]: z[k] for k in z.files if k.startswith("debug_")}
                return LabelResult(z["dense"], z["sparse_uv"], z["sparse_labels"], debug)
        except (zipfile.BadZipFile, OSError, ValueError, KeyError, EOFError) as e:
            raise DataError(f"{path}: corrupt label file ({e.__class__.__name__}: {e}); "
                            "rerun stages=[label] to relabel it") from None

    def skipped(self) -> dict[str, str]:
        """Frame key -> the reason it was skipped."""
        out = {}
        for p in sorted((self.root / "skipped").glob("*.txt")):
            lines = p.read_text().splitlines()
            out[p.stem] = lines[0].strip() if lines else ""
        return out

    def labelled(self) -> list[str]:
        return sorted(p.stem for p in (self.root / "frames").glob("*.npz"))

    def write_manifest(self) -> dict:
        skipped = self.skipped()
        reasons: dict[str, int] = {}
        for r in skipped.values():
            r = DATA_ERROR if r.startswith(DATA_ERROR) else r  # the rest of it names a file
            reasons[r] = reasons.get(r, 0) + 1
        manifest = {"labelled": len(self.labelled()), "skipped": skipped, "skip_reasons": reasons}
        atomic_write_text(self.root / "manifest.json", json.dumps(manifest, indent=2))
        return manifest
