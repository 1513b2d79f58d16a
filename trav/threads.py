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

* ``omp_wait_policy: passive`` (default): trav exports ``OMP_WAIT_POLICY=PASSIVE`` (unless the
  user exported one), so an OpenMP thread that waits at a barrier sleeps instead of spinning
  for a core another process holds. With 2 threads on 2 cores that other jobs kept busy, that
  alone took a ``bench/contention.py --quick`` training epoch from 10-99 s to 1.4-4.1 s.
  ``omp_wait_policy: default`` leaves the OpenMP library's own policy.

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


WAIT_POLICIES = ("passive", "default")


def apply_threads(n: int, wait_policy: str = "passive") -> int:
    """Make ``n`` the intra-op thread count of this process and of the processes it starts.

    ``wait_policy="passive"`` also exports ``OMP_WAIT_POLICY=PASSIVE`` unless the user set one;
    OpenMP reads it when torch loads, so it takes effect only before ``import torch``.
    """
    if wait_policy not in WAIT_POLICIES:
        raise ConfigError(f"omp_wait_policy={wait_policy!r}: must be one of {', '.join(WAIT_POLICIES)}")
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
    return apply_threads(n, str(cfg.get("omp_wait_policy", "passive")))
