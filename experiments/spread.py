"""Rows with their spread: runs of one row (the seeds of ``table.seeds=N``) -> mean ± std,
and the rule that decides which value of a column is bold.

A *row* of a table is every finished run with the same dataset and method name. Runs whose
numbers are identical count once (the labels of a sweep's jobs come from one shared label
store, so the seeds of a labeling run repeat one measurement, they do not sample it); the
remaining runs are grouped by their config without ``seed`` and ``dataset.seed`` (a table
sweep ties the synthetic world's seed to the run's) (and ``paths.*``, ``table.*``):
each group is one row, averaged over its ``n`` runs (sample std, ``ddof=1``).

The tie rule (:func:`mark_best`): a column's best mean is bold only where it beats the
runner-up by more than the two stds combined (``|m1 - m2| > s1 + s2``); otherwise the best and
every row within that margin of it are *tied*, shown in italics. Without any spread (every
row one run) the best value is bold, ties of the shown value all bold, as before.
Reads plain dicts only (no torch, no trav import).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

#: config key prefixes that never tell two rows apart (and ``seed``: what a row averages over)
IGNORED_PREFIXES = ("paths.", "table.")
#: keys a row averages over: the run's seed and the synthetic world's, which a table sweep ties
#: to it (``table.world_seed: ${seed}``)
SEED_KEYS = ("seed", "dataset.seed")


@dataclass
class Row:
    """One table row: per metric key, the mean and sample std (None with one run) in [0, 1]."""

    dataset: str
    name: str
    mean: dict[str, float | None]
    std: dict[str, float | None]
    n: int                       # runs averaged (distinct numbers)
    dirs: list[str] = field(default_factory=list)  # every run dir behind the row
    seeds: list = field(default_factory=list)

    @property
    def dir(self) -> str:
        return self.dirs[0]


def flatten(d, prefix: str = "") -> dict[str, object]:
    """Nested dict -> ``{"a.b.c": value}``."""
    if isinstance(d, dict):
        out = {}
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: d}


#: config sections read only by a stage of that name (or, ``ros``, only by the live node):
#: a run that did not run the stage is not another variant for a difference there (a sweep
#: that spans a trav update which added map or node settings stays one row per method)
STAGE_SECTIONS = ("map", "predict", "adapt", "inspect", "export", "ros")


def _ignored(cfg: dict) -> tuple[str, ...]:
    """Key prefixes that cannot change this run's metrics (:data:`IGNORED_PREFIXES`, and the
    sections of :data:`STAGE_SECTIONS` whose stage the run did not run)."""
    stages = {str(s) for s in (cfg.get("stages") or [])}
    return IGNORED_PREFIXES + tuple(f"{sec}." for sec in STAGE_SECTIONS if sec not in stages)


def _variant_key(cfg: dict) -> tuple:
    flat, ignored = flatten(cfg), _ignored(cfg)
    return tuple(sorted((k, repr(v)) for k, v in flat.items()
                        if k not in SEED_KEYS and not k.startswith(ignored)))


def mean_std(values: list[float | None]) -> tuple[float | None, float | None]:
    """Mean and sample std (``ddof=1``) of the values present; std None with fewer than 2."""
    v = [float(x) for x in values if x is not None]
    if not v:
        return None, None
    m = sum(v) / len(v)
    if len(v) < 2:
        return m, None
    return m, math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))


def group_rows(dataset: str, name: str, runs: list[dict], keys: list[str], strip: str = "") -> list[Row]:
    """The rows of runs that share ``(dataset, name)``. ``runs`` are :func:`collect` dicts
    (``metrics``, ``config``, ``dir``); ``keys`` the metric keys the table shows, reported
    without the ``strip`` prefix. Variants that differ in config (not just in seed) become
    separate rows, named ``name (key=value, ...)`` by the keys that differ."""
    unique: list[tuple[dict, list[str]]] = []
    for r in runs:  # identical numbers: one measurement, however many runs showed it
        vals = [r["metrics"].get(k) for k in keys]
        for u, dirs in unique:
            if vals == [u["metrics"].get(k) for k in keys]:
                dirs.append(r["dir"])
                break
        else:
            unique.append((r, [r["dir"]]))
    variants: dict[tuple, list[tuple[dict, list[str]]]] = {}
    for u in unique:
        variants.setdefault(_variant_key(u[0]["config"]), []).append(u)
    out = []
    reps = [flatten(v[0][0]["config"]) for v in variants.values()]
    ignored = tuple(set().union(*(_ignored(v[0][0]["config"]) for v in variants.values()))) if variants else ()
    diff = sorted(k for k in set().union(*reps) if len({repr(f.get(k)) for f in reps}) > 1
                  and k not in SEED_KEYS and not k.startswith(ignored)) if len(reps) > 1 else []
    for members, flat in zip(variants.values(), reps, strict=True):
        mean, std = {}, {}
        for k in keys:
            mean[k[len(strip):]], std[k[len(strip):]] = mean_std([m[0]["metrics"].get(k) for m in members])
        label = name
        if len(reps) > 1:
            tag = ", ".join(f"{k}={flat.get(k)}" for k in diff[:3]) or members[0][0]["dir"].rsplit("/", 1)[-1]
            label = f"{name} ({tag})"
        out.append(Row(dataset, label, mean, std, len(members), [d for m in members for d in m[1]],
                       sorted({m[0]["config"].get("seed") for m in members}, key=str)))
    return out


def mark_best(means: list[float | None], stds: list[float | None], higher: bool,
              spread: bool) -> list[str]:
    """Per row of one column: ``"bold"``, ``"tied"`` or ``""`` (see the module docstring).

    ``means``/``stds`` in the units shown; ``spread``: the table has rows of several runs
    (else the no-spread rule: bold the best value as rounded, all of its ties)."""
    marks = [""] * len(means)
    have = [i for i, m in enumerate(means) if m is not None]
    if len(have) < 2:
        return marks
    sign = 1.0 if higher else -1.0
    if not spread:
        shown = {i: round(means[i], 1) for i in have}
        best = max(sign * v for v in shown.values())
        for i in have:
            if sign * shown[i] == best:
                marks[i] = "bold"
        return marks
    order = sorted(have, key=lambda i: -sign * means[i])
    s = {i: stds[i] or 0.0 for i in have}
    b, r = order[0], order[1]
    if sign * (means[b] - means[r]) > s[b] + s[r]:
        marks[b] = "bold"
        return marks
    for i in order:
        if sign * (means[b] - means[i]) <= s[b] + s[i]:
            marks[i] = "tied"
    return marks


def cell(mean: float | None, std: float | None, mark: str, spread: bool, scale: float = 100.0) -> str:
    """``"96.5 ± 0.4"`` (percent, one decimal), ``**...**`` bold, ``*...*`` tied, ``–`` missing."""
    if mean is None:
        return "–"
    text = f"{scale * mean:.1f}"
    if spread and std is not None:
        text += f" ± {scale * std:.1f}"
    return f"**{text}**" if mark == "bold" else f"*{text}*" if mark == "tied" else text


def spread_note(rows: list[Row]) -> str:
    """The sentence under a table that says how many runs each row is and what the marks mean."""
    ns = sorted({r.n for r in rows})
    if ns == [1]:
        runs = max(len(r.dirs) for r in rows)
        return (f"One run per row ({runs} runs with identical numbers count once: e.g. labels shared "
                f"through the label store, which do not depend on the seed)." if runs > 1 else "")
    what = f"n={ns[0]} runs" if len(ns) == 1 else "n runs (column n)"
    return (f"Mean ± std (sample std) over {what} per row, seeds {', '.join(str(s) for s in rows[0].seeds)} "
            "(on a synthetic dataset each seed is also the world's: table.world_seed follows seed); "
            "**bold**: the best mean beats the runner-up by more than their two stds combined; "
            "*italic*: tied for best (within that margin).")
