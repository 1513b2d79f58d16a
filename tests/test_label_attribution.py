"""experiments.label_attribution on frames built by hand, where each step's loss is known (ours, RALCF,
EVAA), and on a tiny sweep of evaa and ralcf runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from experiments.label_attribution import (
    EVAA_STEPS,
    RALCF_STEPS,
    STEPS,
    NotAttributed,
    attribute,
    attribute_label,
    class_table,
    ralcf_attribute,
    step_masks,
)

# a 1 x 8 strip of pixels, one per case; classes: each pixel its own region
#   0: traversable, in at every step but the label            -> lost by retrieval
#   1: traversable, its region got a P- prompt, never back     -> lost by p_neg
#   2: traversable, out of SAM(fp), back in sim and M_sem, no P+ in its region -> lost by p_pos
#   3: traversable, never in at any step                       -> lost by sam_fp
#   4: traversable and labelled: right                         -> -1
#   5: obstacle, added by the final SAM call (out until then)  -> final_sam
#   6: obstacle, in SAM(fp) and then in every step             -> sam_fp
#   7: ignore (255)                                            -> -1
GT = np.array([[1, 1, 1, 1, 1, 0, 0, 255]], np.uint8)
CLASSES = np.arange(8, dtype=np.int32).reshape(1, 8)


def _debug():
    sam_fp = np.array([[1, 1, 0, 0, 1, 0, 1, 0]], bool)
    sim = np.array([[1, 1, 1, 0, 1, 0, 1, 0]], bool)
    sem = np.array([[1, 1, 1, 0, 1, 0, 1, 0]], bool)
    pos = np.array([[0, 0], [1, 0], [4, 0], [6, 0]], np.float32)  # (u, v): P+ on pixels 0, 1, 4, 6
    neg = np.array([[1, 0]], np.float32)                          # P- on pixel 1
    cands = np.array([[[0, 0, 0, 0, 1, 1, 1, 0]],                 # chosen: 4, 5, 6
                      [[1, 0, 0, 0, 1, 1, 1, 0]]], bool)
    return {"sam_fp_mask": sam_fp, "sim_mask": sim, "sem_mask": sem, "pos_prompts": pos, "neg_prompts": neg,
            "candidates": cands, "chosen": np.int64(0)}


def test_each_step_loses_what_it_should():
    inside = step_masks(_debug(), CLASSES)
    label = _debug()["candidates"][0].astype(np.uint8)
    att = attribute(GT, label, inside)
    names = [STEPS[k] if k >= 0 else None for k in att[0]]
    assert names == ["retrieval", "p_neg", "p_pos", "sam_fp", None, "final_sam", "sam_fp", None]


def test_the_class_table_counts_each_step():
    inside = step_masks(_debug(), CLASSES)
    att = attribute(GT, _debug()["candidates"][0].astype(np.uint8), inside)
    md = class_table([(CLASSES, GT, att)], {0: "dirt", 5: "rock"})
    row = {ln.split("|")[1].strip(): [c.strip() for c in ln.split("|")[2:-1]] for ln in md.splitlines()[2:]}
    assert row["dirt"][:3] == ["traversable (lost)", "1", "100.0"]
    assert row["dirt"][3 + STEPS.index("retrieval")] == "100.0"
    assert row["rock"][:3] == ["obstacle (added)", "1", "100.0"] and row["rock"][3 + STEPS.index("final_sam")] == "100.0"
    assert "7" not in row  # the ignored pixel is no row


# --- RALCF: parallel camera and LiDAR streams, their mean, a dense CRF ---------------------------
# a 1 x 16 strip, one case per pixel: (GT, label, camera score, LiDAR score (NaN: none), step)
NAN = np.nan
RALCF_CASES = [
    (1, 0, 0.1, 0.8, "camera"),   # lost: only the camera said no, and its vote pulled the mean to 0.45
    (1, 0, 0.9, 0.0, "lidar"),    # lost: only the LiDAR said no (mean 0.45)
    (1, 0, 0.2, 0.4, "both"),     # lost: both said no
    (1, 0, 0.3, NAN, "no_lidar"),  # lost: the camera said no, the LiDAR said nothing
    (1, 0, 0.9, 0.3, "crf"),      # lost: fused 0.6 was traversable, the CRF removed it
    (1, 0, 0.9, NAN, "crf"),      # lost: fused = camera 0.9, the CRF removed it
    (0, 1, 0.9, 0.2, "camera"),   # added: only the camera called it traversable (mean 0.55)
    (0, 1, 0.9, NAN, "no_lidar"),  # added: the camera alone (no LiDAR there)
    (0, 1, 0.3, 0.9, "lidar"),    # added: only the LiDAR (mean 0.6)
    (0, 1, 0.8, 0.7, "both"),     # added: both
    (0, 1, 0.1, 0.6, "crf"),      # added: fused 0.35, the CRF added it
    (0, 1, 0.2, NAN, "crf"),      # added: fused 0.2, the CRF added it
    (1, 1, 0.9, 0.9, None),       # right
    (0, 0, 0.1, 0.1, None),       # right
    (255, 1, 0.9, 0.9, None),     # ignored
    (1, 0, 0.9, 0.9, "fusion"),   # lost, fused set to 0.2 by hand below: does not follow from the streams
]


def _ralcf_frame():
    from trav.labelers.ralcf import fuse_mean

    gt, label, cam, lid, want = (list(c) for c in zip(*RALCF_CASES, strict=True))
    cam = np.array([cam], np.float32)
    lid = np.array([lid], np.float32)
    fused = fuse_mean(lid, cam)  # as RalcfLabeler.label
    fused[0, -1] = 0.2
    debug = {"camera_score": cam, "lidar_score": lid, "fused": fused}
    return np.array([gt], np.uint8), np.array([label], np.uint8), debug, want


def test_ralcf_each_stream_and_the_crf_lose_what_they_should():
    gt, label, debug, want = _ralcf_frame()
    att = ralcf_attribute(gt, label, debug)
    assert att.dtype == np.int8 and att.shape == gt.shape
    assert [RALCF_STEPS[k] if k >= 0 else None for k in att[0]] == want
    assert attribute_label("ralcf", gt, label, debug).tolist() == att.tolist()


def test_ralcf_mean_fusion_never_reaches_the_fusion_step():
    """With the labeler's own fusion (the mean, or the defined one), ``fusion`` stays empty: a
    wrong pixel always goes to a stream or the CRF."""
    from trav.labelers.ralcf import fuse_mean

    rng = np.random.default_rng(0)
    cam = rng.uniform(0, 1, (40, 50)).astype(np.float32)
    lid = rng.uniform(0, 1, (40, 50)).astype(np.float32)
    lid[rng.uniform(size=lid.shape) < 0.3] = np.nan
    cam[:4] = 0.5  # on the threshold
    gt = rng.integers(0, 2, cam.shape).astype(np.uint8)
    label = rng.integers(0, 2, cam.shape).astype(np.uint8)
    att = ralcf_attribute(gt, label, {"camera_score": cam, "lidar_score": lid, "fused": fuse_mean(lid, cam)})
    assert ((att >= 0) == (gt != label)).all()
    assert not (att == RALCF_STEPS.index("fusion")).any()
    assert set(np.unique(att[att >= 0])) == {RALCF_STEPS.index(s) for s in ("camera", "lidar", "both", "no_lidar", "crf")}


def test_the_class_table_takes_the_labelers_steps():
    gt, label, debug, _ = _ralcf_frame()
    classes = np.where(gt == 1, 1, 2).astype(np.int32)  # one traversable class, one obstacle class
    md = class_table([(classes, gt, ralcf_attribute(gt, label, debug))], {1: "road", 2: "grass"}, RALCF_STEPS)
    head = [c.strip() for c in md.splitlines()[0].split("|")[1:-1]]
    assert head == ["class", "GT", "pixels", "wrong", *RALCF_STEPS]
    row = {ln.split("|")[1].strip(): [c.strip() for c in ln.split("|")[2:-1]] for ln in md.splitlines()[2:]}
    # road: 8 pixels, 7 lost (camera 1, lidar 1, both 1, no_lidar 1, fusion 1, crf 2)
    assert row["road"][:3] == ["traversable (lost)", "8", "87.5"]
    assert row["road"][3:] == ["12.5", "12.5", "12.5", "12.5", "12.5", "25.0"]
    # grass: 7 pixels (the ignored one is no pixel of it), 6 added (crf 2, each other step 1 but fusion)
    one, two = f"{100 / 7:.1f}", f"{100 * 2 / 7:.1f}"
    assert row["grass"][:3] == ["obstacle (added)", "7", "85.7"]
    assert row["grass"][3:] == [one, one, one, one, "", two]


def test_evaa_every_wrong_pixel_is_the_footprint_sam_mask():
    gt = np.array([[1, 1, 0, 0, 255]], np.uint8)
    mask = np.array([[1, 0, 1, 0, 1]], bool)
    debug = {"candidates": np.stack([~mask, mask]), "chosen": np.int64(1)}
    att = attribute_label("evaa", gt, mask.astype(np.uint8), debug)
    assert att.tolist() == [[-1, EVAA_STEPS.index("sam_fp"), 0, -1, -1]] and EVAA_STEPS == ("sam_fp",)
    with pytest.raises(NotAttributed, match="labeler=footprint"):
        attribute_label("footprint", gt, mask.astype(np.uint8), debug)


def _run_dir(d: Path, tmp: Path, labeler: str) -> Path:
    """A run dir as trav.run leaves it for ``stages=[label]`` (its resolved config.yaml), on the tiny world."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from tests.synthetic_tiny import TINY_OVERRIDES
    from trav.run import CONF_DIR

    extra = ["labeler.crf_backend=torch"] if labeler == "ralcf" else []
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            f"labeler={labeler}", "stages=[label]", *TINY_OVERRIDES, *extra, f"dataset.root={tmp / 'world'}",
            f"paths.labels_dir={tmp / 'labels'}", "label.figures=0"])
    d.mkdir(parents=True)
    (d / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    return d


def test_a_table1_sweep_is_attributed_whole(tmp_path: Path, capsys):
    """evaa and ralcf runs of one sweep dir (and a labeler with no step list, skipped with a
    message): each run gets its own step list in its table and figures."""
    from experiments.label_attribution import main

    sweep = tmp_path / "sweep"
    _run_dir(sweep / "0_evaa", tmp_path, "evaa")
    _run_dir(sweep / "1_ralcf", tmp_path, "ralcf")
    assert main([str(sweep), "--frames", "2"]) == 0
    for run, steps in (("0_evaa", EVAA_STEPS), ("1_ralcf", RALCF_STEPS)):
        md = (sweep / run / "attribution" / "attribution.md").read_text()
        assert f"labeler={run[2:]}" in md
        head = next(ln for ln in md.splitlines() if ln.startswith("| class"))
        assert [c.strip() for c in head.split("|")[5:-1]] == list(steps)
        assert len([ln for ln in md.splitlines() if ln.startswith("| ")]) >= 2  # a class row at least
        assert list((sweep / run / "attribution").glob("attr_*.png"))
    # a labeler without steps: that run is refused with a message, the rest still attributed
    _run_dir(sweep / "2_footprint", tmp_path, "footprint")
    capsys.readouterr()
    assert main([str(sweep), "--frames", "1"]) == 1
    assert "labeler=footprint" in capsys.readouterr().err
    assert (sweep / "1_ralcf" / "attribution" / "attribution.md").is_file()
