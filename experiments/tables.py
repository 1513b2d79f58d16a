"""Sweep dirs -> the paper's tables as markdown.

``python -m experiments.tables SWEEP_DIR [SWEEP_DIR ...] [--out DIR]``

Every run dir ``trav.run`` leaves holds ``config.yaml`` (resolved) and ``metrics.json`` (flat);
a Hydra job also has ``.hydra/overrides.yaml``. :func:`collect` turns each into a row,
named from its config (not its folder name, so hand-made runs and renamed dirs work too):

- labeling (Tables I/III): the labeler's name, ``ours w/o RP`` when ``labeler.refined_prompts``
  is false (``ablation=wo_rp``), ``ours w/o RS`` when ``labeler.retrieval`` is not the
  negative-activation one (``ablation=wo_rs``);
- estimation (Tables II/IV): ``ours`` for ``model=dual_stream loss=refined``, ``w/o LiDAR
  branch`` (``model=image_only``), ``w/o refined loss`` (``loss=lovasz_dense``), Table II's
  baselines by their (model, loss) pair (:data:`BASELINE_NETWORKS`: ``EVAA``, ``FtFoot``,
  ``V-STRONG``), otherwise ``<model>+<loss>``; `` (labels: <labeling name>)`` is added when
  the training labels are not the row's own (ours, or the baseline's labeler).

:func:`labeling_table` / :func:`estimation_table` print the metrics in percent with one
decimal, best per column in bold (per dataset; lower is better for FPR and FNR), with a
Dataset column when the rows span several datasets. Runs whose rows would get the same name
and the same numbers (e.g. the labels of every run of a network sweep) are shown once; runs
that differ only in ``seed`` (``table.seeds=N``) are one row, ``mean ± std`` over the seeds
with the number of runs in the header, bold only where the best mean beats the runner-up by
more than the two stds combined, else the tied rows in italics (``experiments/spread.py``);
same name but other config differences get the config keys that differ appended.
``table_classes.md`` (``experiments/class_table.py``) averages the per-class rates the same way.
This module reads files only (no torch; trav.io for atomic writes), so it is cheap to call from a
Hydra callback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from experiments.class_table import class_table
from experiments.runs import (  # noqa: F401  (re-exported: the tables' public names)
    BASELINE_NETWORKS,
    DATASET_NAMES,
    ESTIMATION_ORDER,
    KNOWN_ABLATIONS,
    LABELING_ORDER,
    NoRunsError,
    _natural,
    _order,
    collect,
    dataset_name,
    estimation_method,
    labeling_method,
)
from experiments.spread import Row, cell, group_rows, mark_best, spread_note

log = logging.getLogger("experiments.tables")

# (metric key, column heading, higher is better)
LABELING_COLUMNS = (("iou", "IoU", True), ("f1", "F1", True), ("precision", "Pre", True),
                    ("recall", "Rec", True))
ESTIMATION_COLUMNS = (("iou", "IoU", True), ("fpr", "FPR", False), ("fnr", "FNR", False),
                      ("ap", "AP", True), ("f1", "F1", True), ("precision", "Pre", True),
                      ("recall", "Rec", True))


# ----------------------------------------------------------------------------- tables


def _table_rows(rows: list[dict], kind: str, columns) -> list[Row]:
    """The rows of a table that has this kind's metrics: one per (dataset, method name), its
    seeds averaged (:func:`experiments.spread.group_rows`)."""
    prefix, name_key = ("label/", "labeling_method") if kind == "labeling" else ("eval/", "estimation_method")
    keys = [prefix + k for k, _, _ in columns]
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        if any(k in r["metrics"] for k in keys):
            groups.setdefault((r["dataset"], r[name_key]), []).append(r)
    return [row for (ds, name), rs in groups.items() for row in group_rows(ds, name, rs, keys, prefix)]


def _markdown(trows: list[Row], columns, order: dict[str, int], title: str) -> str:
    datasets = list(dict.fromkeys(t.dataset for t in trows))
    multi = len(datasets) > 1
    ns = {t.n for t in trows}
    spread = max(ns) > 1
    n_col = spread and len(ns) > 1
    method = f"Method (n={next(iter(ns))})" if spread and not n_col else "Method"
    head = (["Dataset"] if multi else []) + [method] + (["n"] if n_col else []) + [h for _, h, _ in columns]
    lines = [title if multi else f"{title} Dataset: {datasets[0]}.", "",
             "| " + " | ".join(head) + " |",
             "|" + "---|" * (2 if multi else 1) + "---:|" * (len(columns) + n_col)]
    for ds in datasets:
        group = sorted((t for t in trows if t.dataset == ds), key=lambda t: (_order(t.name, order), _natural(t.dir)))
        marks = [mark_best([None if t.mean[k] is None else 100 * t.mean[k] for t in group],
                           [None if t.std[k] is None else 100 * t.std[k] for t in group], higher, spread)
                 for k, _, higher in columns]
        for j, t in enumerate(group):
            lead = ([ds if j == 0 else ""] if multi else []) + [t.name] + ([str(t.n)] if n_col else [])
            cells = [cell(t.mean[k], t.std[k], marks[c][j], spread) for c, (k, _, _) in enumerate(columns)]
            lines.append("| " + " | ".join(lead + cells) + " |")
    note = spread_note(trows)
    return "\n".join(lines) + "\n" + (f"\n{note}\n" if note else "")


def _num_shards(row: dict) -> int:
    return int(((row["config"].get("label") or {}).get("num_shards")) or 1)


SHARD_NOTE = ("{n} sharded label run(s) left out (label.num_shards > 1: each scored only its "
              "shard's frames). Score the whole store with one unsharded run of the same "
              "config (label.num_shards=1; the frames are labelled already, so it only evaluates).")


def labeling_table(rows: list[dict]) -> str:
    """Tables I/III: the labels against the dataset's GT (``label/*``), in percent.

    Runs of a sharded labeling (``label.num_shards > 1``) are left out: their metrics cover
    one shard's frames, and the rates cannot be merged exactly."""
    whole = [r for r in rows if _num_shards(r) == 1]
    n_sharded = sum(1 for r in rows if _num_shards(r) > 1 and "label/iou" in r["metrics"])
    trows = _table_rows(whole, "labeling", LABELING_COLUMNS)
    if not trows:
        raise NoRunsError(SHARD_NOTE.format(n=n_sharded) if n_sharded else
                          "no run has labeling metrics (label/iou ...: stages=[label] on a split with GT)")
    md = _markdown(trows, LABELING_COLUMNS, LABELING_ORDER,
                   "**Traversability labeling** (Tables I/III): labels vs ground truth, %; best in bold.")
    return md + (f"\n{SHARD_NOTE.format(n=n_sharded)}\n" if n_sharded else "")


def estimation_table(rows: list[dict]) -> str:
    """Tables II/IV: the network on the test split (``eval/*``), in percent."""
    trows = _table_rows(rows, "estimation", ESTIMATION_COLUMNS)
    if not trows:
        raise NoRunsError("no run has estimation metrics (eval/iou ...: stages=[...,eval])")
    return _markdown(trows, ESTIMATION_COLUMNS, ESTIMATION_ORDER,
                     "**Traversability estimation** (Tables II/IV): network vs test-split ground "
                     "truth at the best-F1 threshold, %; best in bold (lowest for FPR, FNR).")


def _write(path: Path, text: str) -> None:
    from trav.io import atomic_write_text  # trav.io imports no torch

    atomic_write_text(path, text)


def write_tables(sweep_dirs: str | Path | list, out_dir: str | Path | None = None,
                 echo: bool = True) -> dict[str, Path]:
    """Collect the runs of one or several sweep dirs (merged) and write
    ``table_labeling.md``, ``table_estimation.md`` and/or ``table_classes.md`` (whichever
    metrics exist) into ``out_dir`` (default: the first sweep dir). Returns
    ``{"labeling"|"estimation"|"classes": path}``."""
    dirs = [sweep_dirs] if isinstance(sweep_dirs, str | Path) else list(sweep_dirs)
    rows = [r for d in dirs for r in collect(d)]
    out = Path(out_dir) if out_dir is not None else Path(dirs[0])
    out.mkdir(parents=True, exist_ok=True)
    incomplete = [r["dir"] for r in rows if not r["complete"]]
    if incomplete:
        log.warning("runs missing a stage's metrics (failed or still running): %s", ", ".join(incomplete))
    written, why = {}, []
    for kind, make in (("labeling", labeling_table), ("estimation", estimation_table), ("classes", class_table)):
        try:
            text = make(rows)
        except NoRunsError as e:
            why.append(str(e))
            continue
        path = out / f"table_{kind}.md"
        _write(path, text)
        written[kind] = path
        if echo:
            print(f"{text}\n({path})\n")
    if not written:
        raise NoRunsError(f"{len(rows)} finished run(s) in {', '.join(map(str, dirs))} but no "
                          "table: " + " ".join(why))
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.tables", description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep_dirs", nargs="+", type=Path, help="Hydra sweep dirs (several merge)")
    ap.add_argument("--out", type=Path, default=None, help="where the tables go (default: the first dir)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        write_tables(args.sweep_dirs, args.out)
    except NoRunsError as e:
        print(f"experiments.tables: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
