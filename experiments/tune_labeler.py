"""Choose a labeler's own knobs on dev worlds, never on a world a reported table scores.

``python -m experiments.tune_labeler labeler=ours --grid labeler.sim_quantile=1,5,10
--grid labeler.sim_margin=0.8,0.9,1.0 [--dev-seeds 100,101,102] [--dev-kinds offroad,urban,campus]
[override ...]``

The procedure, the same for every labeler:

1. Every point of the grid (the product of the ``--grid`` lists) labels the training split
   (``stages=[label]``) of each dev world: ``dataset.seed`` = each of ``--dev-seeds``, and with
   ``--dev-kinds`` each of those world kinds (``dataset.kind``; one knob for every kind of
   scene, as a scene-agnostic labeler needs); all other settings are the command's overrides
   on trav's defaults.
2. A point's score is its label IoU (``label/iou``) averaged over the dev worlds; the best
   point wins, ties to the first point in grid order (the grid's first values are the paper's
   or the current defaults, so a tie keeps them).
3. The tuner prints the table of every point and the winner as the lines to put in the
   labeler's ``conf/labeler/<name>.yaml``, with the command that chose them.

Dev worlds are those of seed ``table.dev_world_seeds`` (100) or more; reported tables use the
seeds below. The tuner refuses a lower seed, and a dataset that is not a generated world (its
GT is what a table scores), before anything is labelled: a knob chosen on the GT it is scored
on is tuned on its own test. The label stores of the dev worlds are the ordinary ones
(``paths.labels_dir``), so a rerun reuses them.
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import sys
from pathlib import Path

from trav.errors import ConfigError, TravError, one_line

log = logging.getLogger("experiments.tune_labeler")

#: datasets whose worlds the tuner can generate anew under a dev seed
WORLDS = ("synthetic", "synthetic_hard")


def parse_grid(items: list[str]) -> list[tuple[str, list[str]]]:
    """``["labeler.sim_margin=0.8,0.9"]`` -> ``[("labeler.sim_margin", ["0.8", "0.9"])]``."""
    grid = []
    for it in items:
        key, sep, values = it.partition("=")
        if not sep or not key or not values:
            raise ConfigError(f"--grid {it!r}: expected key=v1,v2,... (e.g. labeler.sim_margin=0.8,0.9,1.0)")
        grid.append((key, values.split(",")))
    return grid


def check_dev_worlds(cfg, seeds: list[int]) -> None:
    """Refuse a world a reported table may score (:class:`ConfigError` naming the key)."""
    if str(cfg.dataset.name) not in WORLDS:
        raise ConfigError(f"dataset={cfg.dataset.name}: the tuner runs on generated worlds only ({', '.join(WORLDS)}): "
                          "a recorded dataset's GT is what its tables score")
    first = int(cfg.table.dev_world_seeds)
    low = [s for s in seeds if s < first]
    if low:
        raise ConfigError(f"--dev-seeds {','.join(map(str, low))}: world seeds below table.dev_world_seeds={first} "
                          "are the reported tables' worlds; tune on seeds from "
                          f"{first} up (e.g. --dev-seeds {first},{first + 1},{first + 2})")


def tune(overrides: list[str], grid: list[tuple[str, list[str]]], seeds: list[int], out: Path,
         run_fn=None, kinds: list[str] | None = None) -> dict:
    """Run the procedure (module docstring); returns ``{"points": [...], "best": {...}}``.

    ``kinds``: world kinds (``dataset.kind``) to tune over, each with every seed; ``None``: the
    overrides' (or the default) kind. ``run_fn(cfg, out_dir) -> metrics`` defaults to
    :func:`trav.run.run`."""
    from trav.run import compose_config

    if run_fn is None:
        from trav.run import run as run_fn

    def cfg_for(extra: list[str]):
        return compose_config([*overrides, "stages=[label]", *extra])

    check_dev_worlds(cfg_for([]), seeds)
    worlds = [(k, s) for k in (kinds or [None]) for s in seeds]
    points = []
    keys = [k for k, _ in grid]
    for values in itertools.product(*[v for _, v in grid]):
        setting = [f"{k}={v}" for k, v in zip(keys, values, strict=True)]
        ious = []
        for kind, s in worlds:
            cfg = cfg_for([*setting, f"dataset.seed={s}", *([f"dataset.kind={kind}"] if kind else [])])
            check_dev_worlds(cfg, [int(cfg.dataset.seed)])
            tag = "_".join(f"{k.split('.')[-1]}{v}" for k, v in zip(keys, values, strict=True)) or "defaults"
            m = run_fn(cfg, out / f"{kind + '_' if kind else ''}seed{s}" / tag)
            ious.append(float(m["label/iou"]))
        points.append({"setting": setting, "iou": ious, "mean_iou": sum(ious) / len(ious)})
        log.info("%s: label IoU %s", " ".join(setting), ious)
    best = max(points, key=lambda p: p["mean_iou"])  # max keeps the first of equal means
    result = {"overrides": overrides, "dev_seeds": seeds, "dev_worlds": [f"{k or 'default'}:{s}" for k, s in worlds],
              "points": points, "best": best}
    out.mkdir(parents=True, exist_ok=True)
    (out / "tune.json").write_text(json.dumps(result, indent=2))
    return result


def report(result: dict, argv: list[str]) -> str:
    keys = [s.split("=")[0] for s in result["points"][0]["setting"]]
    lines = ["| " + " | ".join(keys) + " | label IoU per dev world | mean |", "|" + "---|" * (len(keys) + 2)]
    for p in result["points"]:
        vals = [s.split("=", 1)[1] for s in p["setting"]]
        mark = "**" if p is result["best"] else ""
        lines.append("| " + " | ".join(vals) + f" | {', '.join(f'{100 * x:.1f}' for x in p['iou'])} | "
                     f"{mark}{100 * p['mean_iou']:.1f}{mark} |")
    chosen = "\n".join(f"{s.split('=')[0].split('.')[-1]}: {s.split('=', 1)[1]}   # chosen by: python -m "
                       f"experiments.tune_labeler {' '.join(argv)}" for s in result["best"]["setting"])
    return ("\n".join(lines) + f"\n\ndev worlds (kind:seed): {', '.join(result['dev_worlds'])}; for the labeler's conf:\n\n"
            + chosen + "\n")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="python -m experiments.tune_labeler", description=__doc__.split("\n\n")[0])
    ap.add_argument("overrides", nargs="*", help="trav overrides (labeler=ours dataset=synthetic_hard ...)")
    ap.add_argument("--grid", action="append", default=[], help="key=v1,v2,...: one axis of the grid")
    ap.add_argument("--dev-seeds", default="100,101,102", help="world seeds (dataset.seed) to tune on")
    ap.add_argument("--dev-kinds", default="", help="world kinds (dataset.kind), each with every dev seed; "
                    "default: the overrides' kind")
    ap.add_argument("--out", type=Path, default=Path("outputs/tune_labeler"), help="where the runs go")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        seeds = [int(s) for s in a.dev_seeds.split(",")]
        kinds = [k for k in a.dev_kinds.split(",") if k] or None
        result = tune(a.overrides, parse_grid(a.grid), seeds, a.out, kinds=kinds)
    except TravError as e:
        print(f"trav: error: {one_line(str(e))}", file=sys.stderr)
        return 1
    print(report(result, argv))
    return 0


if __name__ == "__main__":
    sys.exit(main())
