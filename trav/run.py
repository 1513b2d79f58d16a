"""trav's entry point: ``python -m trav.run [group=option ...] [key=value ...]``.

:func:`run` is the pure core (config in, flat metrics out) that tests call without the CLI;
:func:`main` is the Hydra wrapper that composes ``conf/config.yaml`` and picks the run dir;
:func:`cli` turns trav's own errors (:mod:`trav.errors`, config errors) into one line.

This module imports no torch at import time: ``--help``, ``--cfg job`` and a config error
return before anything heavy loads, and the ``threads`` setting (:mod:`trav.threads`) is
applied before torch creates its thread pool.
"""

from __future__ import annotations

import json
import logging
import os
import random
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from trav.errors import ConfigError, TravError, one_line
from trav.registry import closest
from trav.threads import configure_threads

log = logging.getLogger("trav")

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
#: set by :func:`cli` so that Hydra raises and trav decides how to print; the user's own
#: HYDRA_FULL_ERROR travels in this variable to the processes trav starts (DDP ranks)
USER_FULL_ERROR = "TRAV_USER_HYDRA_FULL_ERROR"
SMOKE_WARNING = ("trainer.fast_dev_run: a smoke run (one batch per stage): "
                 "its metrics check the plumbing and are not results")


def seed_everything(seed: int) -> None:
    import numpy as np

    random.seed(seed)
    np.random.seed(seed)
    try:
        import torch

        torch.manual_seed(seed)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def format_metrics(metrics: dict[str, float]) -> str:
    """A two-column markdown table of the flat metrics dict."""
    if not metrics:
        return "(no metrics)"
    w = max(len(k) for k in metrics)
    lines = [f"| {'metric'.ljust(w)} | value |", f"|{'-' * (w + 2)}|-------|"]
    for k, v in metrics.items():
        val = f"{v:.4f}" if isinstance(v, float) else str(v)
        lines.append(f"| {k.ljust(w)} | {val} |")
    return "\n".join(lines)


def process_rank() -> int:
    """This process's rank in a multi-process (DDP) training, 0 otherwise. Lightning's DDP
    launcher re-runs ``python -m trav.run ...`` for ranks > 0 with these variables set."""
    return int(os.environ.get("LOCAL_RANK", os.environ.get("RANK", "0")) or 0)


def _hydra_n_jobs() -> int | None:
    """``hydra.launcher.n_jobs`` of a multirun with a parallel launcher (joblib), else None."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return None
    hc = HydraConfig.get()
    if str(hc.mode) != "RunMode.MULTIRUN":
        return None
    n = hc.launcher.get("n_jobs") if hc.launcher is not None else None
    return None if n is None else int(n)


def run(cfg: DictConfig, output_dir: str | Path | None = None) -> dict[str, float]:
    """Run the stages of ``cfg.stages`` and return their metrics as one flat dict.

    Writes into ``output_dir`` (default: Hydra's run dir): ``config.yaml`` (resolved),
    ``metrics.json`` and the stages' subfolders (``figures/``, ...). In a
    ``trainer.fast_dev_run`` smoke run every stage sees one batch and the metrics carry
    ``run/fast_dev_run: 1``.
    """
    configure_threads(cfg, _hydra_n_jobs())  # before the stages import torch
    from trav.io import atomic_write_text
    from trav.quiet import quiet_third_party
    from trav.stages import STAGES, RunContext

    quiet_third_party()
    if output_dir is None:
        from hydra.core.hydra_config import HydraConfig

        output_dir = HydraConfig.get().runtime.output_dir
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    unknown = [s for s in cfg.stages if s not in STAGES]
    if unknown:
        raise ConfigError(f"stages: unknown stages {unknown}{closest(str(unknown[0]), STAGES)}; "
                          f"available: {', '.join(STAGES)}")
    seed_everything(int(cfg.seed))
    # DDP ranks > 0 only join the training; labels, evaluation and the outputs are rank 0's
    rank = process_rank()
    if rank == 0:
        atomic_write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    ctx = RunContext(cfg=cfg, out_dir=out)
    if ctx.fast_dev_run and rank == 0:
        ctx.metrics["run/fast_dev_run"] = 1.0
        log.warning(SMOKE_WARNING)
    for stage in cfg.stages:
        if rank > 0 and stage != "train":
            continue
        log.info("stage %s", stage)
        ctx.metrics.update(STAGES[stage](ctx))
        if rank == 0:
            atomic_write_text(out / "metrics.json", json.dumps(ctx.metrics, indent=2))
    if rank == 0:
        atomic_write_text(out / "metrics.json", json.dumps(ctx.metrics, indent=2))
    return ctx.metrics


def _flat_keys(node, prefix: str = "") -> list[str]:
    out = []
    for k, v in node.items():
        key = f"{prefix}{k}"
        out.append(key)
        if isinstance(v, dict):
            out += _flat_keys(v, key + ".")
    return out


def check_added_keys(cfg: DictConfig, overrides: list[str]) -> None:
    """Reject ``+key=value`` overrides that add a key to trav's own settings (``train``,
    ``eval``, ``label``, ``inspect``, the top level): nothing would read it. Keys added to a
    plugin node are checked against its constructor when it is built, and third-party nodes
    (``trainer``, ``logger``) take any key their class takes."""
    own = set(OmegaConf.to_container(OmegaConf.load(CONF_DIR / "config.yaml"))) - {"defaults", "hydra"}
    groups = {p.name for p in CONF_DIR.iterdir() if p.is_dir()}
    plain = OmegaConf.to_container(cfg, resolve=False)
    for o in overrides:
        if not o.startswith("+") or o.startswith("++"):
            continue
        key = o[1:].split("=", 1)[0]
        top = key.split(".")[0]
        if "/" in key or top in groups or top == "hydra" or (top not in own and "." in key):
            continue
        valid = [k for k in _flat_keys(plain) if k != key and k.split(".")[0] in own]
        raise ConfigError(f"{o}: {key} is not a trav setting, so nothing would read it"
                          f"{closest(key, valid)}; set an existing key without '+'")


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> float | None:
    from hydra.core.hydra_config import HydraConfig

    try:
        check_added_keys(cfg, list(HydraConfig.get().overrides.task))
        metrics = run(cfg)
    except Exception as e:  # a single run's user error: one line, before Hydra adds its own
        line = None if _user_full_error() or _hydra_n_jobs() is not None else error_line(e, sys.argv[1:])
        if line is None or str(HydraConfig.get().mode) != "RunMode.RUN":
            raise
        _exit_with(line)
    if process_rank() > 0:
        return None
    print(format_metrics(metrics))
    out = Path(HydraConfig.get().runtime.output_dir)
    if (out / "eval_table.md").is_file():  # the Table II/IV-style row of this run
        print("\n" + (out / "eval_table.md").read_text())
    if metrics.get("run/fast_dev_run"):
        print(f"WARNING: {SMOKE_WARNING}")
    print(f"outputs: {out}")
    return None


def compose_config(overrides: list[str] = ()) -> DictConfig:
    """The config ``python -m trav.run OVERRIDES`` runs with (Hydra's compose API on ``conf/``),
    unresolved; Hydra's global state is cleared before and after, so it can be called from
    anywhere (a test, a script, a node, an error handler inside a Hydra app)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            return compose(config_name="config", overrides=list(overrides))
    finally:
        GlobalHydra.instance().clear()


def _closest_config_key(full_key: str, argv: list[str]) -> str:
    """`` (did you mean X?)`` for an unknown ``full_key``, from the config composed without it."""
    rest = [a for a in argv if not a.startswith("-") and "=" in a
            and a.lstrip("+~").split("=", 1)[0] != full_key and not a.startswith("hydra")]
    try:
        cfg = compose_config(rest)
    except Exception:  # the other overrides fail too: no suggestion
        return ""
    keys = _flat_keys(OmegaConf.to_container(cfg, resolve=False))
    parent = full_key.rpartition(".")[0]
    near = [k for k in keys if k.rpartition(".")[0] == parent] if parent in keys else []
    return closest(full_key, near) or closest(full_key, keys)


def error_line(e: BaseException, argv: list[str]) -> str | None:
    """The one-line message for a user error (trav's own or a config error); None for a bug."""
    from hydra.errors import HydraException

    if isinstance(e, TravError):
        return one_line(str(e))
    if isinstance(e, HydraException):
        missing, options = getattr(e, "missing_cfg_file", None), getattr(e, "options", None)
        if missing and options:  # group=option with no such option file
            group, _, option = str(missing).rpartition("/")
            return (f"{group}={option}: no such option{closest(option, options)}; available: "
                    f"{', '.join(options)} (conf/{group}/)")
        cause = e.__cause__
        full_key = getattr(cause, "full_key", None)
        if full_key and "not in struct" in str(cause):
            return (f"{full_key}: no such setting{_closest_config_key(full_key, argv)} "
                    "(a '+' would add a key that nothing reads)")
        text = one_line(str(e))
        return f"{text}; {one_line(str(cause))}" if cause is not None and str(cause) not in text else text
    return None


def _user_full_error() -> bool:
    return os.environ.get(USER_FULL_ERROR, os.environ.get("HYDRA_FULL_ERROR", "0")) == "1"


def _exit_with(line: str) -> None:
    print(f"trav: error: {line} (HYDRA_FULL_ERROR=1 shows the traceback)", file=sys.stderr)
    sys.exit(1)


def _check_config_print(argv: list[str]) -> None:
    """``--cfg job`` (``-c``) prints the config without running, so :func:`main`'s check of
    ``+key=value`` never runs: a ``+train.epoch=3`` that a run refuses would print as if it
    were a setting. Check the added keys here first (no torch is imported)."""
    if not any(a in ("--cfg", "-c") or a.startswith("--cfg=") for a in argv):
        return
    overrides = [a for a in argv if not a.startswith("-") and "=" in a and not a.lstrip("+~").startswith("hydra")]
    if not any(o.startswith("+") and not o.startswith("++") for o in overrides):
        return
    check_added_keys(compose_config(overrides), overrides)


def cli(argv: list[str] | None = None) -> None:
    """``python -m trav.run``: Hydra's CLI, with trav's errors as one line on stderr and exit
    status 1 (``HYDRA_FULL_ERROR=1`` shows the traceback). Other exceptions keep theirs."""
    argv = sys.argv[1:] if argv is None else argv
    user_full = os.environ.setdefault(USER_FULL_ERROR, os.environ.get("HYDRA_FULL_ERROR", "0"))
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra re-raises; trav prints
    try:
        _check_config_print(argv)
        main()
    except BrokenPipeError:  # `--help | head`: the reader left; no traceback for that
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(1)
    except Exception as e:
        line = None if user_full == "1" else error_line(e, argv)
        if line is None:
            raise
        _exit_with(line)


if __name__ == "__main__":
    if not CONF_DIR.is_dir():
        sys.exit(f"trav: config folder {CONF_DIR} not found; install trav from a clone with 'pip install -e .'")
    cli()
