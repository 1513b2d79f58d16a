"""experiments.label_attribution on a frame built by hand, where each step's loss is known."""

from __future__ import annotations

import numpy as np

from experiments.label_attribution import STEPS, attribute, class_table, step_masks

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
