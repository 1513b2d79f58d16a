"""Labeling speed on the CPU: seconds per frame for each labeler and backend, and how many
times each frame's image passes through each network.

Run: ``python bench/labeling.py [--frames 5] [--threads 1] [--kind offroad]
[--image-size 320 192] [--lidar 32 1024] [--camera-size 1920 1200] [--with-sam] [--with-dinov2]``.
Prints one markdown table. Not a test: nothing is asserted.

* Camera-resolution rows (``--camera-size``, default 1920 x 1200, RELLIS-3D's camera;
  ``0 0`` turns them off): the same frames upsampled to that size (``Calib.scaled``), so each
  labeler labels at the resolution a real camera records, with the shipped backends at their
  working resolutions (``segmenter.work_size``, ``features.resize_long``); the masks it makes
  are at camera resolution. Timed over ``--camera-frames`` frames.

* World: trav's ``synthetic`` dataset through the registry (one sequence of ``frames + 3``
  frames, cached under ``paths.cache_dir`` like every synthetic world; ``--cache`` moves it).
  Paper-like sensors: ``--image-size 960 600 --lidar 64 2048``.
* Labelers: every one in ``LABELERS``, built from ``conf/labeler/<name>.yaml`` (with the
  dataset's per-kind ``labeling:`` values, as a run composes them) and the run's footprint,
  times every backend its constructor takes: segmenters ``opencv`` (+ ``sam vit_b`` with
  ``--with-sam``), features ``effnet_lite0`` (+ ``dinov2 vit_s`` with ``--with-dinov2``).
  ``sam`` and ``dinov2`` have RANDOM weights (speed does not depend on the weights; no
  checkpoint needed); the backends come from ``bench/labeling_backends.py``.
* s/frame: median of ``labeler.label(seq, frame)`` over the timed frames (frame loading
  excluded, as in ``label/seconds_per_frame``), after one warm-up frame. SAM vit_b takes ~30 s
  per image on a CPU core, so ``sam`` rows time ``--sam-frames`` (1) frames, warm up once for
  all of them, and run at 320 x 192 only.
* passes/frame: the backends' own ``image_passes`` counters over the timed frames, divided by
  their number (the paper's pipeline: SAM encoder once, feature backbone once); a forward
  hook on each network's first layer cross-checks them (footer).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=5, help="timed frames per row (after 1 warm-up)")
    ap.add_argument("--sam-frames", type=int, default=1, help="timed frames per sam row")
    # one thread by default: on a shared machine more threads than idle cores oversubscribe
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--kind", default="offroad", help="synthetic scene kind: offroad | urban | campus")
    ap.add_argument("--image-size", type=int, nargs=2, default=[320, 192], metavar=("W", "H"))
    ap.add_argument("--lidar", type=int, nargs=2, default=[32, 1024], metavar=("BEAMS", "STEPS"),
                    help="LiDAR beams x azimuth steps (paper-like: 64 2048)")
    ap.add_argument("--camera-size", type=int, nargs=2, default=[1920, 1200], metavar=("W", "H"),
                    help="rows at this camera resolution (frames upsampled); 0 0: none")
    ap.add_argument("--camera-frames", type=int, default=3, help="timed frames per camera-size row")
    ap.add_argument("--with-sam", action="store_true", help="add sam vit_b rows (random init; slow on CPU)")
    ap.add_argument("--with-dinov2", action="store_true", help="add dinov2 vit_s rows (random init)")
    ap.add_argument("--cache", default=None, help="synthetic world cache (default: paths.cache_dir)")
    return ap.parse_args()


ARGS = parse_args()
# thread pools size themselves at import: pin them before numpy / torch / cv2 load
for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_v] = str(ARGS.threads)
REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "bench")]

import inspect as pyinspect  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from hydra import compose, initialize_config_dir  # noqa: E402
from labeling_backends import build_backends, count_passes  # noqa: E402

from trav.labelers.base import SkipFrame  # noqa: E402
from trav.registry import LABELERS  # noqa: E402
from trav.run import CONF_DIR  # noqa: E402  (importing trav.run registers every plugin)
from trav.stages.context import RunContext  # noqa: E402

torch.set_num_threads(ARGS.threads)
cv2.setNumThreads(ARGS.threads)
SAM_SIZE = (320, 192)  # the only image size sam rows run at on a CPU


def compose_cfg(labeler: str):
    """The run's config for ``labeler`` on the benchmark's small synthetic world."""
    W, H = ARGS.image_size
    beams, steps = ARGS.lidar
    over = [f"labeler={labeler}", "dataset=synthetic", f"dataset.kind={ARGS.kind}",
            "dataset.num_sequences=1", "dataset.test_sequences=0",
            f"dataset.frames_per_sequence={ARGS.frames + 3}",  # warm-up + timed + spares for skips
            f"dataset.image_size=[{W},{H}]", f"dataset.lidar.beams={beams}",
            f"dataset.lidar.azimuth_steps={steps}", "dataset.workers=1", "dataset.progress=false"]
    if ARGS.cache:
        over.append(f"paths.cache_dir={ARGS.cache}")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=over)


def combos(labeler_cls, segs: list[str], feats: list[str]) -> list[tuple[str | None, str | None]]:
    """(segmenter, features) pairs for a labeler: only the backends its constructor takes."""
    params = pyinspect.signature(labeler_cls).parameters
    return [(s, f) for s in (segs if "segmenter" in params else [None])
            for f in (feats if "features" in params else [None])]


def time_row(labeler, seq, frames, names, backends, hooks, warmup: bool, n_timed: int):
    """(median s/frame, {backend: passes/frame}, {backend: hooked passes/frame}, skipped)."""
    used = [n for n in names if n is not None]
    for n in used:
        if backends[n][0] == "seg":
            backends[n][1]._image = None  # a previous row may have left this frame encoded
    todo, skipped, ts = list(frames), 0, []
    while todo and (warmup or len(ts) < n_timed):
        frame = todo.pop(0)
        if not warmup and not ts:  # start counting at the first timed frame
            for n in used:
                backends[n][1].image_passes = 0
                hooks[n].clear()
        t0 = time.perf_counter()
        try:
            labeler.label(seq, frame)
        except SkipFrame:
            skipped += 1
            continue
        dt = time.perf_counter() - t0
        if warmup:
            warmup = False
        else:
            ts.append(dt)
    if not ts:
        return float("nan"), {}, {}, skipped
    k = len(ts)
    passes = {n: backends[n][1].image_passes / k for n in used}
    hooked = {n: len(hooks[n]) / k for n in used if backends[n][2] is not None}
    return statistics.median(ts), passes, hooked, skipped


def at_camera_size(frame, W: int, H: int):
    """``frame`` as a W x H camera would record it: the image upsampled (bilinear), the
    calibration scaled, GT / ego mask nearest; the scan is unchanged."""
    from dataclasses import replace

    w0, h0 = frame.calib.image_size

    def nearest(m):
        return None if m is None else cv2.resize(m.astype(np.uint8), (W, H), interpolation=cv2.INTER_NEAREST).astype(m.dtype)

    return replace(frame, image=cv2.resize(frame.image, (W, H), interpolation=cv2.INTER_LINEAR),
                   calib=frame.calib.scaled(W / w0, H / h0), gt=nearest(frame.gt), ego_mask=nearest(frame.ego_mask))


def main() -> None:
    W, H = ARGS.image_size
    load0 = os.getloadavg()
    t_start = time.perf_counter()
    sam_ok = ARGS.with_sam and (W, H) == SAM_SIZE
    backends = build_backends(skip_sam=not sam_ok)  # name -> (kind, backend, first layer)
    hooks = {n: count_passes(b[2]) for n, b in backends.items()}
    segs = ["opencv"] + (["sam vit_b"] if sam_ok else [])
    feats = ["effnet_lite0"] + (["dinov2 vit_s"] if ARGS.with_dinov2 else [])

    cfg0 = compose_cfg(LABELERS.names()[0])
    ctx = RunContext(cfg0, Path(tempfile.gettempdir()))  # out_dir: nothing is written there
    t0 = time.perf_counter()
    seq = ctx.dataset.sequences("all")[0]
    frames = [seq[i] for i in range(len(seq))]
    t_world = time.perf_counter() - t0

    CW, CH = ARGS.camera_size
    big = [at_camera_size(fr, CW, CH) for fr in frames] if CW > 0 and CH > 0 else []
    rows, hook_ok, sam_warm = [], True, False
    plan = [(n, s, f, W, H, frames) for n in sorted(LABELERS.names(), key=lambda n: (n != "ours", n))
            for s, f in combos(LABELERS.get(n), segs, feats)]
    if big:  # the shipped backends at camera resolution
        plan += [(n, s, f, CW, CH, big) for n in sorted(LABELERS.names(), key=lambda n: (n != "ours", n))
                 for s, f in combos(LABELERS.get(n), ["opencv"], ["effnet_lite0"])]
    for name, s, f, w, h, fr in plan:
        cfg = compose_cfg(name)
        cls = LABELERS.get(name)
        params = pyinspect.signature(cls).parameters
        extra = {"footprint": RunContext(cfg, ctx.out_dir).footprint()} if "footprint" in params else {}
        if s is not None:
            extra["segmenter"] = backends[s][1]
        if f is not None:
            extra["features"] = backends[f][1]
        labeler = LABELERS.build(cfg.labeler, **extra)
        sam = s is not None and s.startswith("sam")
        warm = not (sam and sam_warm)  # SAM's kernels are chosen once for every sam row
        n = ARGS.sam_frames if sam else ARGS.frames if fr is frames else ARGS.camera_frames
        med, passes, hooked, skipped = time_row(labeler, seq, fr, (s, f), backends, hooks, warm, n)
        sam_warm |= sam
        hook_ok &= all(hooked[k] == passes[k] for k in hooked)
        cell = {k: f"{v:g}" for k, v in passes.items()}
        rows.append(f"| {name} | {s or '-'} | {f or '-'} | {w} x {h} | {med:.3f} | "
                    f"{cell.get(s, '-')} | {cell.get(f, '-')} |" + (f" ({skipped} skipped)" if skipped else ""))
        print(rows[-1], file=sys.stderr, flush=True)  # progress while the slow rows run

    beams, steps = ARGS.lidar
    print(f"CPU, {torch.get_num_threads()} torch thread(s) (OMP/MKL/OpenBLAS/OpenCV pinned to "
          f"{ARGS.threads}); {ARGS.kind} synthetic world, LiDAR {beams} x {steps}; "
          f"load average {load0[0]:.2f} at start, {os.getloadavg()[0]:.2f} at end\n")
    print("| labeler | segmenter | features | image size | s/frame | segmenter passes/frame | feature passes/frame |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    print("\n".join(rows))
    print(f"\ns/frame: median of labeler.label() over {ARGS.frames} frames ({ARGS.sam_frames} for sam) "
          "after one warm-up frame (sam rows share one warm-up); frame loading excluded.")
    if big:
        eff, ocv = backends["effnet_lite0"][1], backends["opencv"][1]
        print(f"{CW} x {CH} rows: the world's {W} x {H} frames upsampled to camera resolution "
              f"(calibration scaled), {ARGS.camera_frames} timed frames; labels at {CW} x {CH}, "
              f"effnet_lite0 working at long side {eff.resize_long} px, opencv at {ocv.work_size} px.")
    print("sam vit_b and dinov2 vit_s have RANDOM weights (timing does not depend on them; the "
          "labels they make mean nothing); opencv and effnet_lite0 are the shipped backends.")
    if ARGS.with_sam and not sam_ok:
        print(f"sam rows skipped: on a CPU they run at {SAM_SIZE[0]} x {SAM_SIZE[1]} only "
              "(bench/device_sam.py times sam on a GPU).")
    print(f"passes: the backends' image_passes counters; forward hooks on each network's first "
          f"layer {'agree' if hook_ok else 'DISAGREE'}.")
    print(f"world load/generation {t_world:.1f} s; total {time.perf_counter() - t_start:.0f} s.")


if __name__ == "__main__":
    main()
