"""Contention: one labeling pass and one training epoch, on a quiet CPU and beside a busy process.

Run: ``python bench/contention.py [--quick] [--settings default,auto,auto-passive,auto-spin,1]
[--busy 1] [--cache DIR]``. Prints one markdown table. Not a test: nothing is asserted.

* Workload: trav's own stages through :func:`trav.run.run` on a synthetic world (default size:
  3 training sequences of 24 frames at 320x192, as ``python -m trav.run`` uses; ``--quick``:
  2 of 6 frames at 160x96, to check the bench runs). ``labeler=ours`` labels the training
  split (``label.overwrite=true``, s/frame as ``label/seconds_per_frame``), then the
  dual-stream network trains one epoch (no LiDAR pretraining, no logger; ``train/seconds``).
* Settings, each in a fresh process so the thread count is set before torch starts its pool:
  ``default`` = torch's own choice and OpenMP's own wait policy (one thread per core: what
  trav did before the ``threads`` setting), ``auto`` = trav's defaults (``threads=auto
  omp_wait_policy=auto``: passive when other processes are busy at start, else OpenMP's own),
  ``auto-passive`` = ``threads=auto omp_wait_policy=passive`` (the default before issue 24),
  ``auto-spin`` = ``threads=auto omp_wait_policy=default``, ``1`` = ``threads=1`` (passive).
* Busy: the bench starts ``--busy`` processes that spin one core each (``while True: pass``)
  before the timed run and stops them afterwards by their own pids.
* ratio = busy / quiet, per setting. Target (issue 12): beside one busy process, at most 2x.
  The machine's other load counts too: take the numbers of a shared machine as indications.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's trav, not another install's
QUICK = ["dataset.num_sequences=3", "dataset.frames_per_sequence=6", "dataset.image_size=[160,96]",
         "train.image_size=[160,96]", "dataset.lidar.beams=16", "dataset.lidar.azimuth_steps=512"]
SETTINGS = ("default", "auto", "auto-passive", "auto-spin", "1")


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a tiny world: checks that the bench runs")
    ap.add_argument("--settings", default=",".join(SETTINGS), help=f"comma-separated, of {', '.join(SETTINGS)}")
    ap.add_argument("--busy", type=int, default=1, help="busy processes beside trav in the 'busy' condition")
    ap.add_argument("--cache", type=Path, default=None, help="synthetic world cache (default: a temp dir)")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--world", type=Path, default=None, help=argparse.SUPPRESS)
    return ap.parse_args()


def overrides(args: argparse.Namespace, world: Path, labels: Path) -> list[str]:
    return [f"dataset.root={world}", f"paths.labels_dir={labels}", "dataset.progress=false",
            *(QUICK if args.quick else [])]


def child(args: argparse.Namespace) -> None:
    """One timed run in this (fresh) process; prints a JSON line."""
    setting = args.child
    from hydra import compose, initialize_config_dir

    from trav.run import CONF_DIR, run
    from trav.threads import available_cores

    threads = {"default": str(available_cores()), "1": "1"}.get(setting, "auto")
    policy = {"default": "default", "auto-spin": "default", "auto": "auto"}.get(setting, "passive")
    with tempfile.TemporaryDirectory() as tmp, initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            *overrides(args, args.world, Path(tmp) / "labels"), f"threads={threads}", f"omp_wait_policy={policy}",
            "stages=[label,train]",
            "label.overwrite=true", "label.figures=0", "trainer.max_epochs=1", "train.pretrain_lidar.enabled=false",
            "~logger", "trainer.enable_progress_bar=false", "+trainer.enable_model_summary=false"])
        m = run(cfg, Path(tmp) / "run")
    import torch

    print(json.dumps({"threads": torch.get_num_threads(), "label_s_per_frame": m["label/seconds_per_frame"],
                      "train_epoch_s": m["train/seconds"]}))


def timed(args: argparse.Namespace, setting: str, world: Path) -> dict:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "MPLBACKEND": "Agg"}
    for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OMP_WAIT_POLICY"):  # each setting decides
        env.pop(k, None)
    cmd = [sys.executable, __file__, "--child", setting,
           "--world", str(world), *(["--quick"] if args.quick else [])]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
    if r.returncode != 0:
        raise SystemExit(f"bench child {setting} failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def start_busy(n: int) -> list[subprocess.Popen]:
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    time.sleep(1.0)  # let them reach the scheduler before timing
    return procs


def stop_busy(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGTERM)
    for p in procs:
        p.wait(timeout=10)


def main() -> None:
    args = parse_args()
    if args.child:
        child(args)
        return
    settings = [s.strip() for s in args.settings.split(",") if s.strip()]
    bad = [s for s in settings if s not in SETTINGS]
    if bad:
        raise SystemExit(f"--settings: unknown {bad}; choose from {', '.join(SETTINGS)}")
    from trav.threads import available_cores

    cache = args.cache or Path(tempfile.mkdtemp(prefix="trav-contention-"))
    world = cache / ("world-quick" if args.quick else "world")
    print(f"cores available: {available_cores()}, load average before: {os.getloadavg()[0]:.2f}; "
          f"world: {world}", file=sys.stderr)
    timed(args, "1", world)  # generates and caches the world (untimed)
    rows = []
    for s in settings:
        quiet = timed(args, s, world)
        procs = start_busy(args.busy)
        try:
            busy = timed(args, s, world)
        finally:
            stop_busy(procs)
        rows.append((s, quiet, busy))
        print(f"done: {s}", file=sys.stderr)
    print(f"\n| setting | threads | label s/frame quiet | busy ({args.busy}) | ratio | train epoch s quiet | busy "
          f"({args.busy}) | ratio |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for s, q, b in rows:
        lq, lb, tq, tb = q["label_s_per_frame"], b["label_s_per_frame"], q["train_epoch_s"], b["train_epoch_s"]
        print(f"| {s} | {q['threads']} | {lq:.3f} | {lb:.3f} | {lb / lq:.2f}x | {tq:.1f} | {tb:.1f} | {tb / tq:.2f}x |")
    print(f"\n{available_cores()} cores; load average after: {os.getloadavg()[0]:.2f} "
          "(other processes on the machine count too)")


if __name__ == "__main__":
    main()
