"""The modules' imports run one way: no module imports (at any depth, top level or inside a
function) a module that imports it back (issue 24: three such circles were broken up)."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _graph() -> dict[str, set[str]]:
    mods = {}
    for pkg in ("trav", "experiments"):
        for py in (REPO / pkg).rglob("*.py"):
            rel = py.relative_to(REPO).with_suffix("")
            name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
            mods[name] = py
    graph: dict[str, set[str]] = {}
    for name, py in mods.items():
        deps = set()
        pkg_parts = name.split(".") if py.name == "__init__.py" else name.split(".")[:-1]
        for node in ast.walk(ast.parse(py.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(pkg_parts[: len(pkg_parts) - node.level + 1] + ([base] if base else []))
                cands = [f"{base}.{a.name}" for a in node.names] + [base]
            elif isinstance(node, ast.Import):
                cands = [a.name for a in node.names]
            else:
                continue
            deps.update(c for c in cands if c in mods and c != name)
        graph[name] = deps
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_imports():
    g = _graph()
    assert "experiments.runs" in g["experiments.tables"] and "trav.errors" in g["trav.io"]


# circles listed here are known and waiting to be broken up (issue 24 broke the last three)
KNOWN: list[list[str]] = []


def test_no_import_circle():
    g = _graph()
    # a module's import of its own package (``from trav.datasets.synthetic import x``) runs that
    # package's __init__, whose re-exports would close a circle that is not one of the code
    for name in g:
        g[name] = {d for d in g[name] if not (name + ".").startswith(d + ".")}
    cycles = [c for c in _cycles(g) if c not in KNOWN]
    assert not cycles, f"import circles: {cycles}"
