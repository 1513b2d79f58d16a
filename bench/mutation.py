"""Mutation check of the method's core modules: does the fast suite notice a wrong method?

Run from the repository root (slow: not part of CI; on a shared machine prefix
``nice -n 19 env OMP_NUM_THREADS=1``)::

    python bench/mutation.py                         # every module in [tool.mutmut], one at a time
    python bench/mutation.py --module trav/metrics.py --module trav/losses/refined.py
    python bench/mutation.py --report                # survivors per module of the last runs only
    python bench/mutation.py --recheck --module trav/metrics.py   # after adding tests: rerun its survivors
    python bench/mutation.py --new-only --module trav/metrics.py  # ... but not those listed as equivalent
    python bench/mutation.py --timeouts                # rerun mutmut's timeouts, one child at a time
    python bench/mutation.py --planted               # the hand-planted bugs of issue 14 (minutes)
    python bench/mutation.py --planted --baseline    # ... against the suite before issue 14's tests

The mutation tool is mutmut (configured in ``pyproject.toml`` under ``[tool.mutmut]``): it
copies the package into ``mutants/``, plants one small change per mutant (an operator, a
constant, a dropped argument, ...) and runs the tests that reach the changed function; a
mutant that no test fails "survives". This script runs mutmut one module at a time (naming
only the mutants not checked yet, see :func:`run_mutmut`), then prints one table: per module, mutants killed / survived / other, the
score (killed / (killed + survived)) and the surviving mutants' names. ``mutmut show NAME``
prints a survivor's diff. Survivors that cannot change behaviour (equivalent mutants) are
listed with the reason in ``docs/mutation.md``.

``--planted`` is a short, independent check: it plants each bug of :mod:`bench.planted` in a
temporary copy of the repository (the working tree is never modified), runs the tests named
for it, and prints whether they caught it.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

COPY = ("trav", "conf", "tests", "experiments", "bench", "pyproject.toml")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    for k, v in {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1",
                 "WANDB_MODE": "disabled", "MPLBACKEND": "Agg"}.items():
        env.setdefault(k, v)
    env.setdefault("TRAV_CACHE_DIR", str(Path(tempfile.gettempdir()) / "trav-cache-mutation"))
    return env


# -- mutmut, one module at a time ----------------------------------------------------------

# mutmut's statuses. "timeout" is not counted as killed (mutmut counts it so): on this machine
# with --max-children 2 mutmut timed out mutants whose tests pass in 4 s when run alone
# (docs/mutation.md); ``--timeouts`` reruns them one at a time for a real verdict.
KILLED = ("killed", "caught by type check")
TIMEOUT = "timeout"


def configured_modules() -> list[str]:
    """Dotted names of the modules ``[tool.mutmut] only_mutate`` selects (pyproject.toml)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["mutmut"]
    files = sorted({p for pat in cfg["only_mutate"] for p in REPO.glob(pat) if p.suffix == ".py"})
    return [".".join(p.relative_to(REPO).with_suffix("").parts) for p in files
            if p.name != "__init__.py"]  # the packages' __init__ files only re-export


def equivalent_mutants() -> dict[str, str]:
    """Mutant name -> reason, from the ``| `name` | reason |`` rows of docs/mutation.md."""
    doc = REPO / "docs" / "mutation.md"
    out = {}
    for line in doc.read_text().splitlines() if doc.is_file() else []:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| `") and len(cells) >= 2 and "__mutmut_" in cells[0]:
            out[cells[0].strip("`")] = cells[1]
    return out


def mutmut_results() -> dict[str, dict[str, list[str]]]:
    """module -> status -> mutant names, from ``mutmut results --all true``."""
    proc = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"], cwd=REPO,
                          env=_env(), capture_output=True, text=True, check=True)
    out: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    for line in proc.stdout.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep and "__mutmut_" in name:
            module = name.split("__mutmut_")[0].rsplit(".x", 1)[0]
            out[module][status].append(name)
    return out


def print_report(modules: list[str]) -> None:
    res, eq = mutmut_results(), equivalent_mutants()
    print("| module | mutants | killed | survived | of which equivalent | no tests | timeout | "
          "not checked / other | score |")
    print("|---|---|---|---|---|---|---|---|---|")
    tot = defaultdict(int)
    listing = []
    for mod in modules:
        st = res.get(mod, {})
        n = sum(len(v) for v in st.values())
        if n == 0:
            print(f"| {mod} | not run | | | | | | |")
            continue
        killed = sum(len(st.get(k, [])) for k in KILLED)
        surv = sorted(st.get("survived", []))
        notests = sorted(st.get("no tests", []))
        timeouts = len(st.get(TIMEOUT, []))
        other = n - killed - len(surv) - len(notests) - timeouts
        equiv = [m for m in surv + notests if m in eq]
        # a timeout is neither a kill nor a survivor until --timeouts has rerun it
        done = n - other - timeouts
        score = f"{100 * killed / done:.1f}%" if done else "not run"
        print(f"| {mod} | {n} | {killed} | {len(surv)} | {len(equiv)} | {len(notests)} | {timeouts} | "
              f"{other} | {score} |")
        for k, v in (("mutants", n), ("killed", killed), ("survived", len(surv)),
                     ("equivalent", len(equiv)), ("no tests", len(notests)), ("timeout", timeouts),
                     ("other", other)):
            tot[k] += v
        listing += [(mod, m, "equivalent" if m in eq else ("no tests" if m in notests else "survived"))
                    for m in surv + notests]
    if tot["mutants"]:
        done = tot["mutants"] - tot["other"] - tot["timeout"]
        print(f"| **all run** | {tot['mutants']} | {tot['killed']} | {tot['survived']} | "
              f"{tot['equivalent']} | {tot['no tests']} | {tot['timeout']} | {tot['other']} | "
              f"{100 * tot['killed'] / max(1, done):.1f}% |")
        print(f"\nscore counting the equivalent survivors as harmless: "
              f"{100 * (tot['killed'] + tot['equivalent']) / max(1, done):.1f}%")
    if FIRST_PASS_RECORD.is_file():
        import json

        first = [k for k in json.loads(FIRST_PASS_RECORD.read_text())
                 if k.split("__mutmut_")[0].rsplit(".x", 1)[0] in modules]
        if first:
            print(f"(of the kills, {len(first)} by a first pass with the modules' own tests: "
                  f"{FIRST_PASS_RECORD.relative_to(REPO)} names them and the tests)")
    print("\nSurvivors (`python -m mutmut show NAME` prints the diff):")
    for _mod, m, kind in listing:
        print(f"  {m}  [{kind}]" + (f"  {eq[m]}" if kind == "equivalent" else ""))


def _meta_path(mod: str, root: Path = REPO) -> Path:
    """Where mutmut keeps its per-file record of ``mod``: ``<root>/mutants/<module path>.py.meta``."""
    return root / "mutants" / (mod.replace(".", "/") + ".py.meta")


def _meta(mod: str, root: Path = REPO) -> dict | None:
    """mutmut's per-file record of ``mod`` under ``root``, or None before its first run."""
    import json

    meta = _meta_path(mod, root)
    return json.loads(meta.read_text()) if meta.is_file() else None


def _copy_repo(dest: Path, ignore) -> None:
    """Copy the files a test run needs (:data:`COPY`) from the repository into ``dest``."""
    for item in COPY:
        src = REPO / item
        if src.is_dir():
            shutil.copytree(src, dest / item, ignore=ignore, dirs_exist_ok=True)
        elif src.is_file():
            shutil.copy2(src, dest / item)


# mutmut exit codes (mutmut.stats.status_by_exit_code): None not checked, 0 survived, 5/33 no tests,
# 36 / -24 / 24 / 152 / 255 timeout (SIGXCPU from its CPU or wall limit)
SURVIVED_CODES = (0, 5, 33)
TIMEOUT_CODES = (36, -24, 24, 152, 255)


#: no single file written under mutmut may be larger (bytes); see :func:`run_mutmut`
FILE_SIZE_LIMIT = 2 * 2**30
#: mutmut is stopped when the disk has less free space than this (bytes)
MIN_FREE_BYTES = 5 * 2**30


def _limit_file_size() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_SIZE_LIMIT, FILE_SIZE_LIMIT))


def _du(path: Path) -> int:
    total = 0
    for dirpath, _dirs, files in os.walk(path):
        for f in files:
            try:
                total += os.lstat(os.path.join(dirpath, f)).st_size
            except OSError:
                pass
    return total


def run_mutmut(modules: list[str], max_children: int, together: bool = False,
               recheck: bool = False, new_only: bool = False, timeouts: bool = False) -> None:
    """``mutmut run`` per module (or, with ``together``, one run over all of them: one clean
    test run instead of one per module).

    mutmut reruns every mutant it is *named*, checked or not, so a module already in
    mutants/ is given by the names of its unchecked mutants (plus, with ``recheck``, of its
    survivors: after adding tests; with ``new_only``, only the survivors not listed as
    equivalent in docs/mutation.md, the quick way to see whether new tests kill their targets);
    a module not run before by its name glob; with ``timeouts``, only its timeouts (the caller
    runs them with one child). Results are kept in mutants/: an interrupted run goes on where
    it stopped. (mutmut itself resets a function's survivors to "not checked" when a new test
    file reaches it; a later plain run checks those.)"""
    equivalent = equivalent_mutants() if new_only else {}

    def names(mod: str) -> list[str]:
        data = _meta(mod)
        if data is None:
            return [] if timeouts else [f"{mod}.*"]
        want = TIMEOUT_CODES if timeouts else (None, *SURVIVED_CODES) if recheck else (None,)
        return [k for k, code in data["exit_code_by_key"].items()
                if code in want and not (code is not None and k in equivalent)]

    groups = [modules] if together else [[m] for m in modules]
    for group in groups:
        todo = [n for mod in group for n in names(mod)]
        print(f"== mutmut: {', '.join(group)}: {len(todo)} mutants to check", file=sys.stderr, flush=True)
        if todo:
            _mutmut_run(REPO, todo, max_children)


def _mutmut_run(cwd: Path, todo: list[str], max_children: int) -> None:
    """``mutmut run`` of the named mutants in ``cwd`` (a repository root with mutants/), with
    the disk guards below."""
    # every mutant's pytest makes its own basetemp, and pytest's cleanup of old ones does not
    # keep up with mutmut's children: a run of a few hundred mutants filled this machine's
    # disk (2026-12-18). Their tmp dirs go under one root, removed when mutmut is done.
    # And the disk filled up once more (2026-12-22) with that root in place: pytest's cleanup
    # (it keeps the last three roots) did not keep up, and a mutant's session writes up to
    # ~700 MB (tests/test_cli_errors.py's drives); so each session now removes its own root
    # when it ends (tests/conftest.py, TRAV_MUTATION_CLEAN_TMP). Also, no file mutmut or a
    # mutant writes may pass FILE_SIZE_LIMIT (RLIMIT_FSIZE: the writer gets SIGXFSZ, which
    # mutmut counts as a kill), and the run stops, naming the root, when less than
    # MIN_FREE_BYTES of disk are left.
    root = Path(tempfile.mkdtemp(prefix="trav-mutation-pytest-"))
    try:
        proc = subprocess.Popen([sys.executable, "-m", "mutmut", "run", "--max-children", str(max_children),
                                 *todo], cwd=cwd, env={**_env(), "PYTEST_DEBUG_TEMPROOT": str(root),
                                                       "TRAV_MUTATION_CLEAN_TMP": "1"},
                                stdout=sys.stderr, preexec_fn=_limit_file_size, start_new_session=True)
        while proc.poll() is None:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                free = shutil.disk_usage(root).free
                if free < MIN_FREE_BYTES:
                    print(f"bench/mutation.py: only {free / 2**30:.1f} GiB of disk left "
                          f"({_du(root) / 2**30:.1f} GiB of it under {root}); stopping mutmut "
                          "before its records are truncated", file=sys.stderr, flush=True)
                    os.killpg(proc.pid, signal.SIGTERM)  # mutmut and its fork server's children
                    proc.wait()
    finally:
        shutil.rmtree(root, ignore_errors=True)


# -- order check: a test that passes alone but fails after another is a false kill ---------

def order_check(modules: list[str], root: Path = REPO) -> int:
    """Run, with no mutant, the tests that reach the modules' functions in the order mutmut
    runs them for a mutant: by mutmut's recorded duration, each file's tests together (a
    module-scoped fixture is shared as in one mutant's run). Returns pytest's exit code.

    mutmut runs a mutant's tests shortest first and counts any failure as a kill, and its clean
    run keeps the files' own order, so a test that changes shared state (a module-scoped
    network moved to the ``meta`` device in place, 2026-12-22) fails the ones after it for
    *every* mutant: all 276 of predictor.py's mutants were "killed" that way. Durations come
    from mutants/mutmut-stats.json; tests it does not know yet run last in each file."""
    import json

    stats = root / "mutants" / "mutmut-stats.json"
    if not stats.is_file():
        print(f"order check: no {stats.relative_to(REPO)} yet (mutmut's first run writes it); skipped",
              file=sys.stderr)
        return 0
    data = json.loads(stats.read_text())
    dur, by_fn = data["duration_by_test"], data["tests_by_mangled_function_name"]
    tests = {t for fn, ts in by_fn.items() if fn.split("__mutmut_")[0].rsplit(".x", 1)[0] in modules
             for t in ts}
    tests = sorted((t for t in tests if (root / t.split("::")[0]).is_file()),
                   key=lambda t: (t.split("::")[0], dur.get(t, float("inf"))))
    print(f"== order check: {len(tests)} tests in mutmut's order, no mutant", file=sys.stderr, flush=True)
    if not tests:
        return 0
    with tempfile.TemporaryDirectory(prefix="trav-order-check-") as tmp:
        return subprocess.call([sys.executable, "-m", "pytest", "-q", "-rf", "-p", "no:cacheprovider",
                                "-p", "no:randomly", "--basetemp", tmp, *tests], cwd=root, env=_env(),
                               stdout=sys.stderr)


def reset_results(modules: list[str]) -> None:
    """Set every verdict of the modules in mutants/ back to "not checked" (after a false-kill
    cause is fixed: the order check above), so that the next run checks them again."""
    import json

    for mod in modules:
        path = _meta_path(mod)
        if path.is_file():
            data = json.loads(path.read_text())
            data["exit_code_by_key"] = dict.fromkeys(data["exit_code_by_key"])
            path.write_text(json.dumps(data))
            print(f"reset: {mod}: {len(data['exit_code_by_key'])} mutants not checked", file=sys.stderr)


# -- first pass: the module's own fast tests, then the full selection for what survives --------

#: the first passes' own copies of the repository and their mutmut caches, one per module set
#: (kept: a rerun goes on)
FIRST_PASS_ROOT = REPO / "mutants-first-pass"
#: which kills in mutants/ came from a first pass, and with which tests
FIRST_PASS_RECORD = REPO / "mutants" / "first-pass.json"


def _set_toml_array(text: str, key: str, values: list[str]) -> str:
    """``text`` with the array value of the top-level-style line ``key = [...]`` (its first
    occurrence at a line start, possibly spanning lines with comments) replaced by ``values``."""
    import json
    import re

    m = re.search(rf"^{re.escape(key)}\s*=\s*\[", text, re.M)
    if m is None:
        raise SystemExit(f"bench/mutation.py: no `{key} = [` line in pyproject.toml's [tool.mutmut]")
    i, depth, quote = m.end(), 1, ""
    while depth:
        c = text[i]
        if quote:
            if c == "\\":
                i += 1
            elif c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c == "#":
            i = text.index("\n", i) - 1
        elif c == "[":
            depth += 1
        elif c == "]":
            depth -= 1
        i += 1
    return text[:m.start()] + f"{key} = {json.dumps(values)}" + text[i:]


def merge_first_pass(main: dict, first: dict) -> list[str]:
    """Copy the first pass's kills into mutmut's record of a module (``main``, its
    ``*.py.meta`` as a dict, changed in place) and return their names: only a real kill
    (exit code 1: a test failed; not a timeout, a crash or pytest's internal error), only a
    mutant ``main`` has not checked, and only in a function whose source hash is the same in
    both records (else the first pass checked other code)."""
    same = {f for f, h in main["hash_by_function_name"].items()
            if first["hash_by_function_name"].get(f) == h}
    merged = [k for k, code in first["exit_code_by_key"].items()
              if code == 1 and k in main["exit_code_by_key"] and main["exit_code_by_key"][k] is None
              and k.rsplit(".", 1)[-1].split("__mutmut_")[0] in same]
    for k in merged:
        main["exit_code_by_key"][k] = 1
    return merged


def seed_from_first_pass(first: dict) -> dict:
    """mutmut's record of a module that mutants/ does not have yet (a fresh machine: mutants/ is
    not in git), made from the first pass's record with every verdict unchecked, for
    merge_first_pass to fill. mutmut, finding a record but no mutated file, generates the file
    and keeps each verdict whose function's hash is unchanged, which is all of them."""
    return {**first, "exit_code_by_key": dict.fromkeys(first["exit_code_by_key"]),
            "durations_by_key": {}, "estimated_durations_by_key": {}, "type_check_error_by_key": {}}


def run_first_pass(modules: list[str], tests: list[str], max_children: int) -> None:
    """Check the modules' unchecked mutants against ``tests`` only (say, their own unit tests,
    a second or so) in a copy of the repository (under FIRST_PASS_ROOT, its own mutmut cache), and
    record each mutant those tests kill as killed in mutants/ (FIRST_PASS_RECORD lists them and
    the tests). The full run that follows then checks only what the first pass left: the
    survivors, which are what cost the full selection's every test (tens of seconds each for
    the map and the folder reader, reached by the end-to-end map and predict tests). A
    first-pass kill is a real kill (a test of the suite fails with the mutant); a function
    whose source differs between the copy and mutants/ is not merged."""
    import json

    import tomllib

    missing = [t for t in tests if not (REPO / t.split("::")[0]).exists()]
    if missing:
        raise SystemExit(f"--first-pass {missing[0]}: no such test file or folder")
    FIRST_PASS_DIR = FIRST_PASS_ROOT / "+".join(m.rsplit(".", 1)[-1] for m in modules)
    FIRST_PASS_DIR.mkdir(parents=True, exist_ok=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "mutants", "mutants-first-pass", ".pytest_cache")
    _copy_repo(FIRST_PASS_DIR, ignore)
    files = [m.replace(".", "/") + ".py" for m in modules]
    text = (REPO / "pyproject.toml").read_text()
    text = _set_toml_array(text, "only_mutate", files)
    # the full selection's --deselect pairs stay (e.g. a grep of trav's source that fails by
    # construction in mutmut's copy)
    sel = tomllib.loads(text)["tool"]["mutmut"]["pytest_add_cli_args_test_selection"]
    deselect = [a for i, a in enumerate(sel) if a == "--deselect" or i and sel[i - 1] == "--deselect"]
    text = _set_toml_array(text, "pytest_add_cli_args_test_selection", tests + deselect)
    cfg = tomllib.loads(text)["tool"]["mutmut"]
    assert cfg["only_mutate"] == files and cfg["pytest_add_cli_args_test_selection"] == tests + deselect
    (FIRST_PASS_DIR / "pyproject.toml").write_text(text)

    todo = []
    for mod in modules:
        data, first = _meta(mod), _meta(mod, FIRST_PASS_DIR)
        done = {k for k, code in first["exit_code_by_key"].items() if code is not None} if first else set()
        todo += ([k for k, code in data["exit_code_by_key"].items() if code is None and k not in done]
                 if data else [f"{mod}.*"])
    print(f"== first pass ({len(tests)} test paths): {len(todo)} mutants to check",
          file=sys.stderr, flush=True)
    if todo:
        _mutmut_run(FIRST_PASS_DIR, todo, max_children)
    # the first pass's own order (its stats): a test failing after another would make false kills
    if order_check(modules, FIRST_PASS_DIR) != 0:
        raise SystemExit("bench/mutation.py: the first pass's tests fail in mutmut's order with no "
                         "mutant (above); nothing merged: fix the test's shared state, then remove "
                         f"{FIRST_PASS_DIR.relative_to(REPO)} and run again")
    record = json.loads(FIRST_PASS_RECORD.read_text()) if FIRST_PASS_RECORD.is_file() else {}
    for mod in modules:
        main_path, main, first = _meta_path(mod), _meta(mod), _meta(mod, FIRST_PASS_DIR)
        if first is None:
            print(f"first pass: {mod}: the first pass made no record of it; nothing merged",
                  file=sys.stderr)
            continue
        if main is None:
            main = seed_from_first_pass(first)
            main_path.parent.mkdir(parents=True, exist_ok=True)
        merged = merge_first_pass(main, first)
        record.update({k: tests for k in merged})
        main_path.write_text(json.dumps(main))
        left = sum(code is None for code in main["exit_code_by_key"].values())
        print(f"first pass: {mod}: {len(merged)} killed by the first pass; {left} left for the "
              "full selection", file=sys.stderr, flush=True)
    FIRST_PASS_RECORD.write_text(json.dumps(record, indent=0, sort_keys=True))


# -- planted bugs --------------------------------------------------------------------------

def run_planted(baseline: bool = False, skip: tuple[str, ...] = (), only: str = "") -> int:
    """Plant each bug of bench/planted.py in a fresh copy, run its tests; 1 if one survives.
    ``baseline``: leave out the tests issue 14 added (what the suite caught before them);
    ``skip``: test files to leave out (e.g. the slow end-to-end ones, on a busy machine);
    ``only``: plant only the bugs whose name contains this text."""
    from bench.planted import EXTRA, PLANTED, RULES

    rows, survived = [], 0
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "mutants", ".pytest_cache")
    for name, rel, old, new, tests in PLANTED:
        if only and only not in name:
            continue
        with tempfile.TemporaryDirectory(prefix="trav-planted-") as tmp:
            root = Path(tmp)
            _copy_repo(root, ignore)
            for rel_i, old_i, new_i in [(rel, old, new), *EXTRA.get(name, [])]:
                path = root / rel_i
                text = path.read_text()
                if text.count(old_i) != 1:
                    raise SystemExit(f"bench/planted.py: {old_i!r} occurs {text.count(old_i)} times in "
                                     f"{rel_i} (must be once); update the planted bug to the current code")
                path.write_text(text.replace(old_i, new_i))
            present = [t for t in dict.fromkeys(tests) if (root / t).exists()
                       and not (baseline and t in RULES) and t not in skip]
            proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                                   *present], cwd=root, env=_env(), capture_output=True, text=True)
            caught = proc.returncode == 1
            if proc.returncode not in (0, 1):
                print(proc.stdout[-3000:], proc.stderr[-3000:], sep="\n", file=sys.stderr)
                raise SystemExit(f"pytest failed to run for {name!r} (exit {proc.returncode})")
            first = next((ln for ln in proc.stdout.splitlines() if ln.startswith("FAILED")), "")
            rows.append((name, "caught" if caught else "SURVIVED", first.removeprefix("FAILED ")[:90]))
            survived += not caught
            print(f"{name}: {rows[-1][1]}", file=sys.stderr, flush=True)
    print("| planted bug | result | first failing test |\n|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")
    print(f"\n{len(rows) - survived} of {len(rows)} planted bugs caught")
    return int(survived > 0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--planted", action="store_true", help="only the hand-planted bugs of issue 14")
    ap.add_argument("--baseline", action="store_true",
                    help="with --planted: without the tests issue 14 added")
    ap.add_argument("--skip", action="append", default=[],
                    help="with --planted: leave out this test file (repeatable)")
    ap.add_argument("--only", default="", help="with --planted: only the bugs whose name contains this")
    ap.add_argument("--module", action="append", default=[],
                    help="a module file or dotted name to run (repeatable; default: all configured)")
    ap.add_argument("--report", action="store_true", help="print the table of the runs so far, run nothing")
    ap.add_argument("--max-children", type=int, default=1, help="mutmut's parallel workers")
    ap.add_argument("--recheck", action="store_true",
                    help="check the chosen modules' survivors again (after adding tests)")
    ap.add_argument("--new-only", action="store_true",
                    help="like --recheck, but leave out the survivors listed as equivalent")
    ap.add_argument("--together", action="store_true",
                    help="one mutmut run over all the chosen modules (saves a clean run per module)")
    ap.add_argument("--first-pass", action="append", default=[], metavar="TESTS",
                    help="first check the unchecked mutants against only these test files or folders "
                         "(repeatable; in a copy under mutants-first-pass/), then the full selection for "
                         "what they leave")
    ap.add_argument("--order-check", action="store_true",
                    help="only run the modules' tests in mutmut's order with no mutant (a failure "
                         "there makes false kills); a run does this first unless --no-order-check")
    ap.add_argument("--no-order-check", action="store_true", help="skip the order check before a run")
    ap.add_argument("--reset", action="store_true",
                    help="set the modules' verdicts back to not checked (after fixing a false-kill cause)")
    ap.add_argument("--timeouts", action="store_true",
                    help="rerun the chosen modules' timeouts only, with one child (a timeout is no verdict)")
    args = ap.parse_args()
    if args.planted:
        return run_planted(args.baseline, tuple(args.skip), args.only)
    if importlib.util.find_spec("mutmut") is None:
        raise SystemExit("bench/mutation.py: mutmut is not installed; install the mutation "
                         "check's extra: pip install -e '.[mutation]' (--planted needs only pytest)")
    modules = configured_modules()
    if args.module:
        wanted = [m.removesuffix(".py").replace("/", ".") for m in args.module]
        unknown = [m for m in wanted if m not in modules]
        if unknown:
            raise SystemExit(f"--module {unknown[0]}: not among [tool.mutmut] only_mutate in "
                             f"pyproject.toml; choose from {', '.join(modules)}")
        modules = wanted
    if args.order_check:
        return order_check(modules)
    if args.reset:
        reset_results(modules)
    if not args.report and not args.no_order_check and order_check(modules) != 0:
        raise SystemExit("bench/mutation.py: the modules' tests fail in mutmut's order with no mutant "
                         "(above): every mutant those tests reach would count as killed; fix the "
                         "test's shared state, then rerun with --reset")
    if args.first_pass and not args.report:
        run_first_pass(modules, args.first_pass, args.max_children)
    if not args.report:
        run_mutmut(modules, 1 if args.timeouts else args.max_children, args.together or args.timeouts,
                   args.recheck or args.new_only, args.new_only, args.timeouts)
    print_report(modules)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
