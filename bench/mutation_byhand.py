"""Check mutmut's mutants as forks of one warm process, for survivors and for modules whose
tests are slow under mutmut's own runner (``python bench/mutation_byhand.py --help``).

mutmut runs each mutant's tests in a child of a fork server that starts bare (torch is not
fork-safe once its threads run), so every mutant pays the imports of torch, Lightning, timm
and the test modules again: ~5-9 s before its first test here. This script imports all of
that once, then forks once per mutant (with ``OMP_NUM_THREADS=1`` no torch thread has started
in the parent) and runs, in the fork, either the tests mutmut's stats say reach the mutated
function (shortest first, ``-x``, as mutmut does) or the test files given with ``--tests``,
with the mutant set through mutmut's own trampoline. Run it in a mutmut ``mutants/`` folder
(the main one or a first pass's copy under ``mutants-first-pass/``): it reads
``mutmut-stats.json`` there and prints one line per mutant, ``<name> killed|survived|no-tests|
codeN``. It writes no verdict into mutmut's records: a kill here is a test of the suite
failing with the mutant, which ``docs/mutation.md`` reports as such.

Note: the script's body is under ``if __name__ == "__main__"`` on purpose: a test that starts
a ``forkserver`` multiprocessing context preloads ``__main__``, which without the guard ran a
second copy of the whole check inside the test (2026-12-22).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("names", help="a file of mutant names, one per line (first word)")
    ap.add_argument("--tests", action="append", default=[],
                    help="run these test files for every mutant instead of the stats' tests (repeatable)")
    ap.add_argument("--also", action="append", default=[],
                    help="run these test files first, before the stats' tests (repeatable)")
    ap.add_argument("--max-test-s", type=float, default=float("inf"),
                    help="leave out tests whose recorded duration is longer (seconds)")
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.path.insert(0, os.getcwd())
    if not os.path.isdir("trav") or not os.path.isfile("mutmut-stats.json") and not args.tests:
        raise SystemExit("bench/mutation_byhand.py: run it in a mutmut mutants/ folder that has "
                         "mutmut-stats.json (mutmut writes it on its first run)")
    import pytest
    import torch  # noqa: F401  (warm imports, shared by every fork)
    from mutmut.mutation.trampoline import set_mutant_under_test

    stats = json.load(open("mutmut-stats.json")) if os.path.isfile("mutmut-stats.json") else {}
    dur, by_fn = stats.get("duration_by_test", {}), stats.get("tests_by_mangled_function_name", {})
    names = [line.split()[0] for line in open(args.names) if line.strip()]
    fixed = args.tests

    def tests_for(name: str) -> list[str]:
        if fixed:
            return list(fixed)
        ts = [t for t in by_fn.get(name.split("__mutmut_")[0], [])
              if dur.get(t, 0) <= args.max_test_s and os.path.exists(t.split("::")[0])]
        return args.also + sorted(ts, key=lambda t: (dur.get(t, 0), t))

    # import every test module once (collection was most of a mutant's time)
    files = sorted({t.split("::")[0] for n in names for t in tests_for(n)})
    for f in files:
        if f.endswith(".py") and os.path.isfile(f):
            try:
                importlib.import_module(f[:-3].replace("/", "."))
            except Exception as e:  # noqa: BLE001 - pytest will say it again in the fork
                print(f"pre-import of {f} failed: {e}", file=sys.stderr)
    for name in names:
        tests = tests_for(name)
        if not tests:
            print(name, "no-tests", flush=True)
            continue
        t0 = time.time()
        pid = os.fork()
        if pid == 0:
            set_mutant_under_test(name)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            os._exit(int(pytest.main(["-x", "-q", "-p", "no:cacheprovider", "-p", "no:randomly", *tests])))
        _, status = os.waitpid(pid, 0)
        code = os.waitstatus_to_exitcode(status)
        verdict = {1: "killed", 0: "survived"}.get(code, f"code{code}")
        print(name, verdict, f"{len(tests)} tests {time.time() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
