"""Numbers in the docs that regenerate: rerun the cheap ones and compare (or rewrite) them.

``python -m experiments.docs_tables --check [--only main,table1]`` reruns each block's command
on a fresh cache, compares every number of the block in the docs with the fresh one and exits
1 when one differs by more than the block's stated spread; ``--write`` puts the fresh tables
into the docs instead. A block is marked in a docs file as::

    <!-- docs_tables:main spread=1.0 -->
    ...a markdown table the command printed...
    <!-- /docs_tables:main -->

``spread`` is in the table's units (points of %): what the same command gives on another
machine or thread count (training sums in another order; ``docs/results.md`` says how much).

The blocks (the cheap ones; the expensive sweeps carry the commit and date they ran on):

- ``main``: the main command, ``python -m trav.run`` (labels, training, evaluation on the
  default world): the label IoU / FPR row and the eval row;
- ``table1``: Table I on the default world, ``python -m trav.run table=labeling``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
BLOCK = re.compile(r"<!-- docs_tables:(\w+)(?: spread=([\d.]+))? -->\n(.*?)<!-- /docs_tables:\1 -->", re.S)
NUMBER = re.compile(r"-?\d+\.\d+")


def _run(args: list[str], cache: Path, out: Path) -> None:
    env = {**os.environ, "TRAV_CACHE_DIR": str(cache), "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    r = subprocess.run([sys.executable, "-m", "trav.run", *args], cwd=REPO, env=env, capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f"trav: error: python -m trav.run {' '.join(args)} failed:\n{r.stderr[-3000:]}")


def main_block(cache: Path) -> str:
    out = cache / "run_main"
    _run([f"hydra.run.dir={out}"], cache, out)
    m = json.loads((out / "metrics.json").read_text())
    label = ("| labels (train split) | IoU | FPR |\n|---|---:|---:|\n"
             f"| `labeler=ours` | {100 * m['label/iou']:.1f} | {100 * m['label/fpr']:.1f} |\n")
    return label + "\n" + (out / "eval_table.md").read_text().strip() + "\n"


def table1_block(cache: Path) -> str:
    sweep = cache / "sweep_table1"
    _run(["table=labeling", f"hydra.sweep.dir={sweep}"], cache, sweep)
    text = (sweep / "table_labeling.md").read_text()
    return "\n".join(ln for ln in text.splitlines() if ln.startswith("|")) + "\n"


MAKERS = {"main": main_block, "table1": table1_block}


def numbers(text: str) -> list[float]:
    return [float(x) for x in NUMBER.findall(text.replace("**", "").replace("*", ""))]


def compare(name: str, old: str, new: str, spread: float) -> list[str]:
    """The differences beyond ``spread``, one line each (empty: the block holds)."""
    a, b = numbers(old), numbers(new)
    if len(a) != len(b):
        return [f"{name}: the docs' block has {len(a)} numbers, the fresh table {len(b)}"]
    return [f"{name}: number {i + 1}: docs {x:g}, fresh {y:g} (spread {spread:g})"
            for i, (x, y) in enumerate(zip(a, b, strict=True)) if abs(x - y) > spread + 1e-9]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.docs_tables", description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="compare the docs with fresh runs; exit 1 on a difference")
    mode.add_argument("--write", action="store_true", help="put the fresh tables into the docs")
    ap.add_argument("--only", default=",".join(MAKERS), help="blocks to rerun, comma-separated")
    a = ap.parse_args(argv)
    wanted = a.only.split(",")
    unknown = [w for w in wanted if w not in MAKERS]
    if unknown:
        print(f"trav: error: --only {','.join(unknown)}: no such block; blocks: {', '.join(MAKERS)}", file=sys.stderr)
        return 1
    found = {m.group(1) for p in DOCS for m in BLOCK.finditer(p.read_text())}
    missing = [w for w in wanted if w not in found]
    if missing:
        print(f"trav: error: no docs block <!-- docs_tables:{missing[0]} --> in README.md or docs/", file=sys.stderr)
        return 1
    fresh = {}
    with tempfile.TemporaryDirectory(prefix="docs_tables_") as d:
        for w in wanted:
            print(f"rerunning {w} ...", flush=True)
            fresh[w] = MAKERS[w](Path(d))
    problems = []
    for p in DOCS:
        text = p.read_text()

        def sub(m, p=p):
            name, spread, body = m.group(1), float(m.group(2) or 0), m.group(3)
            if name not in fresh:
                return m.group(0)
            problems.extend(f"{p.relative_to(REPO)}: {x}" for x in compare(name, body, fresh[name], spread))
            head = f"<!-- docs_tables:{name}" + (f" spread={m.group(2)}" if m.group(2) else "") + " -->\n"
            return head + fresh[name] + f"<!-- /docs_tables:{name} -->"

        new = BLOCK.sub(sub, text)
        if a.write and new != text:
            p.write_text(new)
            print(f"wrote {p.relative_to(REPO)}")
    if a.check:
        for line in problems:
            print(line)
        print("docs_tables: " + ("the docs hold" if not problems else f"{len(problems)} number(s) moved"))
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
