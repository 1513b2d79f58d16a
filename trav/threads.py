"""How many intra-op threads torch (and OpenMP/MKL) may use: the ``threads`` setting.

A robot computer, a shared server, a sweep's parallel jobs or DataLoader workers always run
beside trav. torch's default (one OpenMP thread per core) then oversubscribes the CPU: a
thread whose core is taken holds up every parallel region while the others spin waiting for
it: one busy process beside trav made a training epoch 6x slower (66 s instead of 11 s).
So trav picks the count and how idle threads wait:

* ``threads: auto`` (default): an ``OMP_NUM_THREADS`` the user exported wins; otherwise the
  cores this process may use (``os.sched_getaffinity``, which honours ``taskset``, cgroups'
  cpusets and SLURM's binding) divided among the processes trav itself starts: the sweep's
  parallel jobs (``hydra.launcher.n_jobs``), the DDP ranks on this machine
  (``trainer.devices`` with a ``ddp`` strategy), less one core per DataLoader worker
  (``train.num_workers``; torch gives each worker one thread). At least 1.
* ``threads: N``: exactly N per process.

* ``omp_wait_policy: passive``: trav exports ``OMP_WAIT_POLICY=PASSIVE`` (unless the user
  exported one), so an OpenMP thread that waits at a barrier sleeps instead of spinning for a
  core another process holds. With 2 threads on 2 cores that other jobs kept busy, that alone
  took a ``bench/contention.py --quick`` training epoch from 10-99 s to 1.4-4.1 s. On a quiet
  machine it costs: a default-world epoch took 1.6x as long as with OpenMP's own policy.
  ``omp_wait_policy: default`` leaves the OpenMP library's own policy.
* ``omp_wait_policy: auto`` (default): ``passive`` when other processes already use half a
  core or more when trav starts (a 0.2 s look at ``/proc/stat``, :func:`choose_wait_policy`),
  else ``default``. Load that starts later is not seen.

:func:`apply_threads` must run before torch creates its thread pool: it exports
``OMP_NUM_THREADS``/``MKL_NUM_THREADS`` (read when torch is imported, and inherited by the
DDP ranks Lightning starts) and calls ``torch.set_num_threads`` when torch is already
imported. This module imports neither torch nor numpy.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Mapping
from typing import Any

from trav.errors import ConfigError

log = logging.getLogger("trav.threads")

#: exported by the user before trav started (read once, so trav's own export does not count)
USER_OMP_NUM_THREADS = os.environ.get("OMP_NUM_THREADS")


def available_cores() -> int:
    """The CPU cores this process may run on (affinity mask, not the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows: no affinity API
        return max(1, os.cpu_count() or 1)


def processes_sharing(cfg: Mapping[str, Any], n_jobs: int | None = None) -> int:
    """How many compute processes trav starts on this machine for ``cfg``: the sweep's
    parallel jobs (``n_jobs``, from Hydra's launcher; -1 = one per core) times the DDP ranks."""
    jobs = 1
    if n_jobs is not None:
        jobs = available_cores() if int(n_jobs) < 0 else max(1, int(n_jobs))
    ranks = 1
    trainer = cfg.get("trainer") or {}
    strategy = str(trainer.get("strategy") or "")
    devices = trainer.get("devices", 1)
    if "ddp" in strategy and isinstance(devices, int) and devices > 1:
        ranks = devices
    return jobs * ranks


def resolve_threads(setting: Any, *, processes: int = 1, workers: int = 0,
                    user_env: str | None = USER_OMP_NUM_THREADS) -> int:
    """The intra-op thread count for ``threads=setting`` (``"auto"``/None or an int >= 1)."""
    if setting is None or str(setting).lower() == "auto":
        if user_env is not None and user_env.strip().isdigit() and int(user_env) > 0:
            return int(user_env)
        return max(1, available_cores() // max(1, processes) - max(0, workers))
    try:
        n = int(setting)
    except (TypeError, ValueError):
        n = 0
    if n < 1 or str(setting).strip() != str(n):
        raise ConfigError(f"threads={setting!r}: must be auto or a whole number >= 1 (e.g. threads=2)")
    return n


WAIT_POLICIES = ("auto", "passive", "default")
#: ``omp_wait_policy: auto`` picks ``passive`` when other processes use at least this many cores
BUSY_CORES = 0.5


def other_load(seconds: float = 0.2) -> float | None:
    """Cores' worth of CPU that other processes used over ``seconds`` (this process sleeps
    meanwhile), from ``/proc/stat``; None where it cannot be read (not Linux)."""
    import time

    def sample() -> tuple[int, int]:
        with open("/proc/stat") as f:
            vals = [int(x) for x in f.readline().split()[1:]]
        idle = vals[3] + (vals[4] if len(vals) > 4 else 0)  # idle + iowait
        return sum(vals) - idle, sum(vals)

    try:
        b0, t0 = sample()
        time.sleep(seconds)
        b1, t1 = sample()
    except (OSError, ValueError, IndexError):
        return None
    cores = os.cpu_count() or 1
    return cores * (b1 - b0) / max(t1 - t0, 1)


def choose_wait_policy(setting: str) -> str:
    """``auto``: ``passive`` when other processes already use at least :data:`BUSY_CORES` of a
    core at start (waiting threads would spin for cores others hold), else ``default`` (the
    OpenMP library's own short spin, faster on a machine trav has to itself); the others as
    given. A load that starts after trav does is not seen."""
    if setting != "auto":
        return setting
    load = other_load()
    policy = "passive" if load is None or load >= BUSY_CORES else "default"
    log.debug("omp_wait_policy=auto: other processes used %s cores at start -> %s",
              "?" if load is None else f"{load:.2f}", policy)
    return policy


def apply_threads(n: int, wait_policy: str = "auto") -> int:
    """Make ``n`` the intra-op thread count of this process and of the processes it starts.

    ``wait_policy="passive"`` also exports ``OMP_WAIT_POLICY=PASSIVE`` unless the user set one;
    OpenMP reads it when torch loads, so it takes effect only before ``import torch``.
    """
    if wait_policy not in WAIT_POLICIES:
        raise ConfigError(f"omp_wait_policy={wait_policy!r}: must be one of {', '.join(WAIT_POLICIES)}")
    # auto looks at the load only where it can still matter: OpenMP reads the policy when torch
    # loads, so once torch is imported (a test process, a second run in one process) it is moot
    if wait_policy == "auto" and "OMP_WAIT_POLICY" not in os.environ and "torch" not in sys.modules:
        wait_policy = choose_wait_policy("auto")
    if wait_policy == "passive":
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    os.environ["OMP_NUM_THREADS"] = str(n)
    os.environ["MKL_NUM_THREADS"] = str(n)
    torch = sys.modules.get("torch")
    if torch is not None and torch.get_num_threads() != n:
        torch.set_num_threads(n)
    return n


def configure_threads(cfg: Mapping[str, Any], n_jobs: int | None = None) -> int:
    """Resolve ``cfg.threads`` for this run and apply it; returns the count."""
    train = cfg.get("train") or {}
    n = resolve_threads(cfg.get("threads", "auto"), processes=processes_sharing(cfg, n_jobs),
                        workers=int(train.get("num_workers", 0) or 0))
    log.debug("intra-op threads: %d (threads=%s, %d cores available)", n, cfg.get("threads", "auto"),
              available_cores())
    return apply_threads(n, str(cfg.get("omp_wait_policy", "auto")))
