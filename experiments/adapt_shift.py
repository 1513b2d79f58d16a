"""Learning while driving on a shifted world (issue 21, part 3): frozen vs adapting vs offline.

``python -m experiments.adapt_shift SHIFT [--seeds 0,1,2] [--out DIR] [--source CKPT]
[--jobs 2] [--collect] [--tag NAME] [override ...]``, with ``SHIFT`` one of :data:`SHIFTS`
(``all --collect [--tag NAME] [--figure PNG]``: every shift's table and one figure of the three):

* ``offroad-campus``, ``offroad-urban``: the start network is trained on the default off-road
  world (the main command, world seed 0; ``--source CKPT`` reuses one) and drives a campus or
  urban world of each seed.
* ``hard-light``: per seed, one ``dataset=synthetic_hard`` world (``lighting: shift``): the start
  network is trained on its two midday sequences, and drives four of its evening / overcast
  sequences (evening, overcast, evening, overcast); two more (one of each) are held out.

Each target world has :data:`FRAMES` frames a sequence (31 s at 2 Hz), so the drive (the
``train`` split, four sequences back to back) lasts just over 2 minutes. Per seed, one
``python -m trav.run stages=[label,train,adapt]`` labels that drive with ``labeler=ours``,
trains the offline ceiling on those labels (``trainer.max_epochs`` :data:`CEILING_EPOCHS`: as
many gradient steps as the main command's 10 epochs on its 72 frames), then replays the drive
with the simulated clock: the frozen start network, the adapting one and the ceiling each
predict every frame as it arrives, and all three are scored on the held-out sequences
(``adapt/gap_closed`` = (adapted - frozen) / (offline - frozen) there, at the end).

The compute budget is what this project's 2-core CPU machine sustains in real time:
``adapt.realtime=true`` on the default campus world (36 s of drive, every frame labelled by
``ours``, the three networks predicting on the main thread) reached 31 gradient steps of batch
4 against a budget of 71 (0.87 steps per second of drive), so the simulated runs get
:data:`STEPS_PER_S` steps per second. The knobs of the learner are the defaults in
``conf/config.yaml`` ``adapt:``; nothing here was chosen on these worlds' GT.

``--tag NAME override ...`` reruns only the adapt stage with the overrides (another budget,
learning rate, buffer) against the untagged runs' start networks and ceilings, under
``SHIFT+NAME``: what limits the gap closed.

Runs already finished under ``--out`` (a ``metrics.json`` with the adapt stage's metrics) are not
run again; ``--collect`` only reads them. Prints a markdown table (mean ± std over seeds, and
each seed) and writes ``adapt_shift_<SHIFT>.png`` (held-out IoU against driven time, mean over
seeds, the three networks) and ``adapt_shift_<SHIFT>.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

#: frames per sequence of a target world: 31 s at the synthetic camera's 2 Hz (four make a 124 s drive)
FRAMES = 62
#: epochs of the offline ceiling on the 248-frame drive (744 frame passes, about the main command's 10 x 72)
CEILING_EPOCHS = 3
#: epochs of the hard world's start network on its 124 midday frames
SOURCE_EPOCHS = 6
#: gradient steps per second of drive: what this machine sustains in real time (module docstring)
STEPS_PER_S = 0.8
#: held-out frames scored per evaluation
HELD_OUT_FRAMES = 16

COMMON = [f"dataset.frames_per_sequence={FRAMES}", "dataset.workers=1", f"adapt.steps_per_s={STEPS_PER_S}",
          f"adapt.held_out_frames={HELD_OUT_FRAMES}", "adapt.split=train", "adapt.held_out_split=test"]


def _hard_split(train: list[int], test: list[int]) -> str:
    names = lambda ix: ",".join(f"offroad_{i:02d}" for i in ix)  # noqa: E731
    return f"dataset.split={{train:[{names(train)}],test:[{names(test)}]}}"


#: shift -> (start-network run or None for the shared off-road source, the target run's overrides)
SHIFTS = {
    "offroad-campus": (None, ["dataset.kind=campus", "dataset.num_sequences=5", "dataset.test_sequences=1"]),
    "offroad-urban": (None, ["dataset.kind=urban", "dataset.num_sequences=5", "dataset.test_sequences=1"]),
    # 8 sequences, 6 of them "test" for the generator's lighting: 00-01 midday; 02, 04, 06
    # evening; 03, 05, 07 overcast
    "hard-light": (["dataset=synthetic_hard", "dataset.num_sequences=8", "dataset.test_sequences=6",
                    f"dataset.frames_per_sequence={FRAMES}", "dataset.workers=1", f"trainer.max_epochs={SOURCE_EPOCHS}",
                    _hard_split([0, 1], [6, 7])],
                   ["dataset=synthetic_hard", "dataset.num_sequences=8", "dataset.test_sequences=6",
                    _hard_split([2, 3, 4, 5], [6, 7])]),
}

REPORT = ("adapt/frozen_iou@120s", "adapt/iou@120s", "adapt/offline_iou@120s", "adapt/frozen_held_out_iou",
          "adapt/held_out_iou", "adapt/offline_held_out_iou", "adapt/gap_closed", "adapt/steps",
          "adapt/frames_labelled", "adapt/seconds_driven")


def trav(args: list[str], log: Path) -> None:
    """``python -m trav.run ARGS`` with one torch thread, its output to ``log``; raises on failure."""
    env = dict(os.environ, OMP_NUM_THREADS="1", HF_HUB_OFFLINE="1", WANDB_MODE="disabled")
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as f:
        r = subprocess.run([sys.executable, "-m", "trav.run", *args], env=env, stdout=f, stderr=subprocess.STDOUT)
    if r.returncode:
        raise RuntimeError(f"trav.run failed ({r.returncode}): see {log}")


def done(run: Path, key: str) -> bool:
    m = run / "metrics.json"
    return m.is_file() and key in json.loads(m.read_text())


def run_seed(shift: str, seed: int, out: Path, source: Path | None, extra: list[str], tag: str = "") -> Path:
    """The start network (hard-light: this seed's midday run) and the target run of one seed.
    With ``tag``: only the adapt stage again, with ``extra`` (e.g. another budget), against the
    untagged run's start network and ceiling (which must have finished), under ``SHIFT+TAG``."""
    src_args, target = SHIFTS[shift]
    if tag:
        first = out / shift / f"seed{seed}"
        ceiling = first / "adapt" / "checkpoints" / "last.ckpt"
        if not ceiling.is_file():
            raise SystemExit(f"--tag {tag}: run {shift} --seeds {seed} without a tag first (no {ceiling})")
        start = first / "source" / "checkpoints" / "last.ckpt" if src_args is not None else source
        run = out / f"{shift}+{tag}" / f"seed{seed}" / "adapt"
        if not done(run, "adapt/seconds_driven"):
            trav(["stages=[adapt]", f"dataset.seed={seed}", *target, *COMMON, f"adapt.checkpoint={start}",
                  f"adapt.offline_checkpoint={ceiling}", *extra, f"hydra.run.dir={run}"], run.parent / "adapt.log")
        return run
    base = out / shift / f"seed{seed}"
    if src_args is not None:
        src_dir = base / "source"
        if not (src_dir / "checkpoints" / "last.ckpt").is_file():
            trav(["stages=[label,train]", f"dataset.seed={seed}", *src_args, *extra, f"hydra.run.dir={src_dir}"],
                 base / "source.log")
        source = src_dir / "checkpoints" / "last.ckpt"
    run = base / "adapt"
    if not done(run, "adapt/seconds_driven"):
        trav(["stages=[label,train,adapt]", f"dataset.seed={seed}", *target, *COMMON,
              f"trainer.max_epochs={CEILING_EPOCHS}", f"adapt.checkpoint={source}", *extra, f"hydra.run.dir={run}"],
             base / "adapt.log")
    return run


def offroad_source(out: Path, extra: list[str]) -> Path:
    """The main command's network (default off-road world, seed 0), trained once under ``out``."""
    d = out / "source_offroad"
    ckpt = d / "checkpoints" / "last.ckpt"
    if not ckpt.is_file():
        trav(["dataset.workers=1", *extra, f"hydra.run.dir={d}"], out / "source_offroad.log")
    return ckpt


def collect(runs: list[Path]) -> list[dict]:
    rows = []
    for r in runs:
        m = json.loads((r / "metrics.json").read_text())
        c = json.loads((r / "adapt_curve.json").read_text())["held_out"]
        rows.append({"run": r, "metrics": {k: float(m[k]) for k in REPORT if k in m}, "curve": c})
    return rows


def table(shift: str, seeds: list[int], rows: list[dict]) -> str:
    def ms(k: str) -> str:
        v = np.array([r["metrics"].get(k, np.nan) for r in rows], dtype=float)
        if not np.isfinite(v).any():
            return "-"
        f = ".0f" if k == "adapt/steps" else ".3f"
        return f"{np.nanmean(v):{f}} ± {np.nanstd(v):{f}}"

    cols = [("frozen", "adapt/frozen_held_out_iou"), ("adapting", "adapt/held_out_iou"),
            ("offline", "adapt/offline_held_out_iou"), ("gap closed", "adapt/gap_closed"),
            ("live frozen @120s", "adapt/frozen_iou@120s"), ("live adapting @120s", "adapt/iou@120s"),
            ("live offline @120s", "adapt/offline_iou@120s"), ("steps", "adapt/steps")]
    lines = [f"**{shift}**, held-out IoU at the end of the drive and live IoU over its last "
             f"10 s, seeds {','.join(map(str, seeds))} (mean ± std over seeds):", "",
             "| " + " | ".join(["seed", *(c for c, _ in cols)]) + " |", "|" + "---|" * (len(cols) + 1)]
    lines.append("| **mean** | " + " | ".join(ms(k) for _, k in cols) + " |")
    def one(m: dict, k: str) -> str:
        if k not in m:  # adapt/gap_closed: the ceiling is not above the frozen network
            return "- (no gap)" if k == "adapt/gap_closed" else "-"
        return f"{m[k]:.0f}" if k == "adapt/steps" else f"{m[k]:.3f}"

    for s, r in zip(seeds, rows, strict=True):
        lines.append(f"| {s} | " + " | ".join(one(r["metrics"], k) for _, k in cols) + " |")
    if any("adapt/gap_closed" not in r["metrics"] for r in rows):
        lines += ["", "(no gap: the offline network is not above the frozen one on the held-out frames, so "
                  "`adapt/gap_closed` is not defined there; the mean is over the other seeds)"]
    return "\n".join(lines)


def figure(shift: str, rows: list[dict], path: Path) -> Path:
    """Held-out IoU against driven time: the adapting network's curve (mean over seeds, each seed
    thin), the frozen and offline networks as levels."""
    return figures({shift: rows}, path)


def figures(panels: dict[str, list[dict]], path: Path) -> Path:
    """One :func:`figure` panel per shift, side by side, in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(6.0 * len(panels), 3.6), squeeze=False)
    for ax, (shift, rows) in zip(axes[0], panels.items(), strict=True):
        _panel(ax, shift, rows)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _panel(ax, shift: str, rows: list[dict]) -> None:
    curves = [np.array([(t, iou) for t, iou, _ in r["curve"]["curve"]]) for r in rows]
    n = min(len(c) for c in curves)
    for c in curves:
        ax.plot(c[:, 0], c[:, 1], color="tab:green", alpha=0.25, lw=1)
    t = curves[0][:n, 0]
    ax.plot(t, np.mean([c[:n, 1] for c in curves], 0), color="tab:green", lw=2, label="adapting")
    for name, colour in (("frozen", "tab:gray"), ("offline", "tab:blue")):
        v = [r["curve"].get(name) for r in rows if r["curve"].get(name) is not None]
        if v:
            ax.axhline(float(np.mean(v)), color=colour, ls="--", lw=1.5, label=f"{name} (mean)")
    ax.set_xlabel("driven time (s)")
    ax.set_ylabel("held-out IoU")
    ax.set_title(f"{shift}: {len(rows)} seeds", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.adapt_shift", description=__doc__.splitlines()[0])
    ap.add_argument("shift", choices=[*sorted(SHIFTS), "all"], help="all: with --collect, every shift's table "
                    "and one figure of all three (--figure)")
    ap.add_argument("--figure", type=Path, help="with 'all': the three-panel figure's path")
    ap.add_argument("--seeds", default="0,1,2", help="world seeds of the target worlds")
    ap.add_argument("--out", type=Path, default=Path("outputs/adapt_shift"))
    ap.add_argument("--source", type=Path, help="offroad-*: the start network (default: the main command, trained once)")
    ap.add_argument("--jobs", type=int, default=1, help="seeds run at once (one torch thread each)")
    ap.add_argument("--collect", action="store_true", help="only read the finished runs")
    ap.add_argument("--tag", default="", help="a variant of the adapt stage (the overrides given) against the "
                    "untagged runs' start networks and ceilings, under SHIFT+TAG")
    ap.add_argument("overrides", nargs="*", help="extra Hydra overrides for every run")
    a = ap.parse_intermixed_args(argv)
    seeds = [int(s) for s in a.seeds.split(",")]
    if a.shift == "all":
        if not a.collect:
            raise SystemExit("all: only with --collect (run each shift by its name)")
        panels = {}
        for shift in SHIFTS:
            name = shift + (f"+{a.tag}" if a.tag else "")
            panels[name] = collect([a.out / name / f"seed{s}" / "adapt" for s in seeds])
            print(table(name, seeds, panels[name]) + "\n")
        print(f"figure: {figures(panels, a.figure or a.out / 'adapt_shift_all.png')}")
        return 0
    name = a.shift + (f"+{a.tag}" if a.tag else "")
    if a.collect:
        runs = [a.out / name / f"seed{s}" / "adapt" for s in seeds]
    else:
        source = a.source
        if SHIFTS[a.shift][0] is None and source is None:
            source = offroad_source(a.out, a.overrides)
        with ThreadPoolExecutor(max(1, a.jobs)) as ex:
            runs = list(ex.map(lambda s: run_seed(a.shift, s, a.out, source, a.overrides, a.tag), seeds))
    rows = collect(runs)
    text = table(name + (f" ({' '.join(a.overrides)})" if a.overrides else ""), seeds, rows)
    print(text)
    (a.out / f"adapt_shift_{name}.md").write_text(text + "\n")
    print(f"\nfigure: {figure(name, rows, a.out / f'adapt_shift_{name}.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
