"""The per-class table of finished runs (``table_classes.md``): each class's share of pixels
predicted traversable (``eval/class/<name>``, written by the eval stage with
``eval_classes.md``), methods as columns, seeds averaged and marked like the estimation table
(``experiments/spread.py``). Reads files only (no torch, no trav import)."""

from __future__ import annotations

from pathlib import Path

from experiments.runs import ESTIMATION_ORDER, NoRunsError, _natural, _order
from experiments.spread import cell, group_rows, mark_best, spread_note


def _class_gt(run_dir: str) -> dict[str, str]:
    """class name -> ``traversable`` / ``not`` from a run's ``eval_classes.md`` ({} without)."""
    path = Path(run_dir) / "eval_classes.md"
    if not path.is_file():
        return {}
    cells = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in path.read_text().splitlines()
             if ln.startswith("| ") and not ln.startswith("| class")]
    return {c[0]: c[1] for c in cells if len(c) >= 2}


def class_table(rows: list[dict]) -> str:
    """The per-class breakdown (``eval/class/<name>``: % of a class's pixels predicted
    traversable at the run's best-F1 threshold) with methods as columns, seeds averaged like
    the estimation table. Best per class by the tie rule: highest for traversable classes,
    lowest for the others."""
    keys = sorted({k for r in rows for k in r["metrics"] if k.startswith("eval/class/")})
    if not keys:
        raise NoRunsError("no run has per-class metrics (eval/class/<name>: eval.per_class on a dataset with classes)")
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        if any(k in r["metrics"] for k in keys):
            groups.setdefault((r["dataset"], r["estimation_method"]), []).append(r)
    trows = [row for (ds, name), rs in groups.items() for row in group_rows(ds, name, rs, keys, "eval/class/")]
    spread = max(t.n for t in trows) > 1
    out = ["**Per class** (eval_classes.md): % of each class's pixels predicted traversable at the "
           "best-F1 threshold: recall for traversable classes (higher is better), FPR for the others "
           "(lower is better)."]
    for ds in dict.fromkeys(t.dataset for t in trows):
        group = sorted((t for t in trows if t.dataset == ds), key=lambda t: (_order(t.name, ESTIMATION_ORDER), _natural(t.dir)))
        gt = {}
        for t in group:
            gt.update(_class_gt(t.dir))
        names = sorted(dict.fromkeys(k[len("eval/class/"):] for k in keys),
                       key=lambda c: (gt.get(c) != "traversable", c))
        head = ["Class", "GT"] + [f"{t.name} (n={t.n})" if spread else t.name for t in group]
        out += ["", f"Dataset: {ds}.", "", "| " + " | ".join(head) + " |", "|---|---|" + "---:|" * len(group)]
        for c in names:
            marks = mark_best([None if t.mean.get(c) is None else 100 * t.mean[c] for t in group],
                              [None if t.std.get(c) is None else 100 * t.std[c] for t in group],
                              gt.get(c) == "traversable", spread)
            cells = [cell(t.mean.get(c), t.std.get(c), m, spread) for t, m in zip(group, marks, strict=True)]
            out.append("| " + " | ".join([c, gt.get(c, "?")] + cells) + " |")
    note = spread_note(trows)
    return "\n".join(out) + "\n" + (f"\n{note}\n" if note else "")
