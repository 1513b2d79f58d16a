"""Finished runs of sweep dirs: collecting them and naming their rows (the paper's method
names), shared by the table modules (:mod:`experiments.tables`, :mod:`experiments.class_table`,
:mod:`experiments.shadow_breakdown`). Reads files only (no torch, no trav import).

A run of ``trainer.fast_dev_run`` (one batch per stage, ``run/fast_dev_run`` in its metrics)
is a smoke test, not a result: :func:`collect` leaves it out and says so.
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import yaml

log = logging.getLogger("experiments.tables")

DATASET_NAMES = {"rellis": "RELLIS-3D", "kitti360": "KITTI-360"}
# ablation options the names above already express (from config values); any other
# `ablation=X` override is appended as " [X]" so an unknown ablation never hides as "ours"
KNOWN_ABLATIONS = {"none", "null", "wo_rp", "wo_rs", "wo_lidar", "wo_refined_loss"}
# row order inside a dataset: the baselines, then ours, then its ablations (the paper's order)
LABELING_ORDER = {"evaa": 0, "ralcf": 1, "footprint": 2, "ours": 100, "ours w/o RP": 101,
                  "ours w/o RS": 102}
ESTIMATION_ORDER = {"EVAA": 0, "FtFoot": 1, "V-STRONG": 2, "ours": 100, "w/o LiDAR branch": 101,
                    "w/o refined loss": 102}
# Table II's baseline networks (conf/experiment/{evaa_net,ftfoot,vstrong}.yaml):
# (model, loss) -> (row name, the labeler whose labels the baseline trains on)
BASELINE_NETWORKS = {("image_only", "evaa"): ("EVAA", "evaa"),
                     ("ftfoot", "ftfoot"): ("FtFoot", "footprint"),
                     ("vstrong", "vstrong"): ("V-STRONG", "evaa")}


class NoRunsError(ValueError):
    """A sweep dir holds no finished run (the message lists what it does hold)."""


# ----------------------------------------------------------------------------- rows


def dataset_name(cfg: dict) -> str:
    ds = cfg.get("dataset") or {}
    name = str(ds.get("name", "?"))
    if name in ("synthetic", "synthetic_hard"):
        return f"{name} ({ds.get('kind', '?')})"
    if name == "folder":
        return f"folder ({Path(str(ds.get('root', '?'))).name})"
    return DATASET_NAMES.get(name, name)


def _ablation_tag(overrides: list[str]) -> str:
    """`` [X]`` for an ``ablation=X`` override these names do not already express."""
    for o in overrides:
        key, _, value = o.lstrip("+~").partition("=")
        if key == "ablation" and value not in KNOWN_ABLATIONS:
            return f" [{value}]"
    return ""


#: labelers whose labels depend on the promptable segmenter (``segmenter=``)
SEGMENTER_LABELERS = {"evaa", "ours"}
#: the default segmenter (no tag in a method's name)
DEFAULT_SEGMENTER = "opencv"


def _segmenter_tag(cfg: dict, labeler: str) -> str:
    """`` [oracle]``, `` [oracle, jitter_px=4]``: a segmenter other than the default, with its
    non-zero noise settings, so that rows of one sweep over segmenters stay apart (a labeler
    that uses no segmenter gets no tag)."""
    seg = cfg.get("segmenter") or {}
    name = str(seg.get("name", DEFAULT_SEGMENTER))
    if labeler not in SEGMENTER_LABELERS or name == DEFAULT_SEGMENTER:
        return ""
    noise = seg.get("noise") or {}
    bits = [f"{k}={v}" for k, v in noise.items() if k != "seed" and v not in (0, 0.0, None)]
    return f" [{', '.join([name, *bits])}]"


def labeling_method(cfg: dict, overrides: list[str] = ()) -> str:
    lab = cfg.get("labeler") or {}
    name = str(lab.get("name", "?"))
    wo = []
    if name == "ours":
        if lab.get("refined_prompts", True) is False:
            wo.append("RP")
        if lab.get("retrieval", "lowest_negative_activation") != "lowest_negative_activation":
            wo.append("RS")
    return (name + (" w/o " + ", ".join(wo) if wo else "") + _segmenter_tag(cfg, name)
            + _ablation_tag(list(overrides)))


def estimation_method(cfg: dict, overrides: list[str] = ()) -> str:
    model = str((cfg.get("model") or {}).get("name", "?"))
    loss = str((cfg.get("loss") or {}).get("name", "?"))
    own_labels = "ours"
    if (model, loss) in BASELINE_NETWORKS:
        name, own_labels = BASELINE_NETWORKS[(model, loss)]
    elif model in ("dual_stream", "image_only") and loss in ("refined", "lovasz_dense"):
        wo = (["w/o LiDAR branch"] if model == "image_only" else []) + \
             (["w/o refined loss"] if loss == "lovasz_dense" else [])
        name = ", ".join(wo) or "ours"
    else:
        name = f"{model}+{loss}"
    labels = labeling_method(cfg)
    if cfg.get("labeler") and labels != own_labels:
        name += f" (labels: {labels})"
    return name + _ablation_tag(list(overrides))


def _natural(path: str) -> list:
    """Sort key: job 10 after job 9."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", path)]


def _describe(root: Path) -> str:
    """What a dir without finished runs holds, for the error message."""
    configs = sorted(p.parent for p in root.rglob("config.yaml") if p.parent.name != ".hydra")
    hydra_only = sorted(p.parent for p in root.rglob(".hydra")
                        if not (p.parent / "config.yaml").is_file())
    bits = []
    if configs:
        bits.append(f"{len(configs)} run dir(s) with config.yaml but no metrics.json (failed, "
                    f"or still running): " + ", ".join(str(p.relative_to(root)) for p in configs[:8]))
    if hydra_only:
        bits.append(f"{len(hydra_only)} Hydra job dir(s) that never got to run(): "
                    + ", ".join(str(p.relative_to(root)) for p in hydra_only[:8]))
    if not bits:
        top = sorted(p.name for p in root.iterdir())
        bits.append("top-level entries: " + (", ".join(top[:12]) if top else "(empty)"))
    return "; ".join(bits)


def collect(sweep_dir: str | Path) -> list[dict]:
    """One row per finished run under ``sweep_dir`` (any depth).

    A row is a dict: ``dir`` (str), ``dataset``, ``labeling_method``, ``estimation_method``
    (str), ``metrics`` (the flat metrics.json), ``config`` (the resolved config.yaml as plain
    dict), ``overrides`` (list[str] from ``.hydra/overrides.yaml``, [] without Hydra) and
    ``complete`` (bool: every stage in ``config.stages`` left metrics). Runs of
    ``trainer.fast_dev_run`` are left out with a warning. Raises
    :class:`NoRunsError` when there is none, listing what the dir holds instead.
    """
    root = Path(sweep_dir)
    if not root.is_dir():
        raise NoRunsError(f"{root}: no such directory")
    rows, orphans, smoke = [], [], []
    for mpath in sorted(root.rglob("metrics.json"), key=lambda p: _natural(str(p))):
        run = mpath.parent
        if not (run / "config.yaml").is_file():
            orphans.append(run)
            continue
        cfg = yaml.safe_load((run / "config.yaml").read_text()) or {}
        metrics = json.loads(mpath.read_text())
        if metrics.get("run/fast_dev_run"):  # one batch per stage: a smoke test, not a result
            smoke.append(run)
            continue
        ov_path = run / ".hydra" / "overrides.yaml"
        overrides = [str(o) for o in (yaml.safe_load(ov_path.read_text()) or [])] if ov_path.is_file() else []
        prefixes = {s: f"{s}/" for s in ("label", "train", "eval")}
        complete = all(any(k.startswith(prefixes[s]) for k in metrics)
                       for s in cfg.get("stages", []) if s in prefixes)
        rows.append({"dir": str(run), "dataset": dataset_name(cfg),
                     "labeling_method": labeling_method(cfg, overrides),
                     "estimation_method": estimation_method(cfg, overrides),
                     "metrics": metrics, "config": cfg, "overrides": overrides,
                     "complete": complete})
    if orphans:
        log.warning("%s: metrics.json without config.yaml (not a trav run?), skipped: %s",
                    root, ", ".join(str(p) for p in orphans))
    if smoke:
        log.warning("%s: %d trainer.fast_dev_run run(s) left out of the tables (one batch per stage: a "
                    "smoke test, not a result): %s", root, len(smoke), ", ".join(str(p) for p in smoke[:8]))
    if not rows:
        only_smoke = f"only {len(smoke)} trainer.fast_dev_run run(s), left out (smoke tests, not results); " if smoke else ""
        raise NoRunsError(f"{root}: no finished runs ({only_smoke}a run dir holds config.yaml and "
                          f"metrics.json). Found: {_describe(root)}")
    return rows



def _order(name: str, order: dict[str, int]) -> tuple:
    base = name.split(" (")[0].split(" [")[0]
    rank = order.get(base, order.get(name, 110 if base.startswith(("ours", "w/o")) else 50))
    return (rank, name)
