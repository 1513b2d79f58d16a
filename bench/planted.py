"""The hand-planted bugs of issue 14: plausible wrong versions of the method's rules, each of
which the fast suite must catch. Used by ``python bench/mutation.py --planted``.

Each entry is ``(name, file, old, new, tests)``: ``old`` must occur exactly once in ``file``
(``EXTRA`` adds further edits to the same bug); the bug is planted in a temporary copy of the repository (the working tree is never
touched) and ``tests`` (pytest paths, relative to the repository root) are run against it.
"""

from __future__ import annotations

# the tests that pin the rules (new in issue 14) plus the older ones around each rule
RULES = ["tests/rules/test_rules_labeling.py", "tests/rules/test_rules_training.py",
         "tests/rules/test_rules_metrics.py", "tests/test_paper_constants.py",
         "tests/test_datamodule_rules.py"]
LOSS_TESTS = ["tests/test_losses.py", "tests/test_module.py", "tests/test_config.py"]
METRIC_TESTS = ["tests/test_metrics.py", "tests/test_tables.py", "tests/test_run.py"]
LABELER_TESTS = ["tests/test_labelers.py", "tests/test_labelers_ours.py",
                 "tests/test_geometry_terrain.py", "tests/test_labelers_synthetic.py"]
VISION_TESTS = ["tests/test_vision_sam.py", "tests/test_vision_weightfree.py"]
PIPELINE = ["tests/test_pipeline.py"]

PLANTED: list[tuple[str, str, str, str, list[str]]] = [
    ("lambda_s 0.4 -> 0.2 (conf and default)", "conf/loss/refined.yaml",
     "lambda_s: 0.4 ", "lambda_s: 0.2 ", [*RULES, *LOSS_TESTS, *PIPELINE]),
    ("sparse CE target flipped (1 - y)", "trav/losses/refined.py",
     "sparse[valid].float())", "1 - sparse[valid].float())", [*RULES, *LOSS_TESTS, *PIPELINE]),
    ("rasterisation: a 1 overwrites a 0", "trav/datasets/datamodule.py",
     "np.argsort(-labels.astype(np.int64), kind=\"stable\")",
     "np.argsort(labels.astype(np.int64), kind=\"stable\")", [*RULES, *LOSS_TESTS, *PIPELINE]),
    ("best-F1 threshold one bin high", "trav/metrics.py",
     "self.lo + k * (self.hi - self.lo) / self.bins",
     "self.lo + (k + 1) * (self.hi - self.lo) / self.bins", [*RULES, *METRIC_TESTS, *PIPELINE]),
    ("best-F1 threshold picked by accuracy", "trav/metrics.py",
     "k = int(np.argmax(f1))", "k = int(np.argmax(tp + tn))", [*RULES, *METRIC_TESTS, *PIPELINE]),
    ("b_g over all points, not the footprint's", "trav/geometry/terrain.py",
     "b_step = geometric_baseline(step, in_footprint, tau)",
     "b_step = geometric_baseline(step, np.ones(len(step), bool), tau)",
     [*RULES, *LABELER_TESTS, *PIPELINE]),
    ("mean_activation computed as a max", "trav/vision/base.py",
     "return a.mean(axis=1)", "return a.max(axis=1)", [*RULES, *LABELER_TESTS, *VISION_TESTS]),
    ("lambda_a dropped from the M_sem rule", "trav/labelers/ours.py",
     "sam_fp.sum() <= self.lambda_a * sim_mask.sum()", "sam_fp.sum() <= sim_mask.sum()",
     [*RULES, *LABELER_TESTS]),
    ("lambda_a on the wrong side of the M_sem rule", "trav/labelers/ours.py",
     "sam_fp.sum() <= self.lambda_a * sim_mask.sum()",
     "self.lambda_a * sam_fp.sum() <= sim_mask.sum()", [*RULES, *LABELER_TESTS]),
]

# further edits that belong to a bug above (by name): the issue changed lambda_s in both places
EXTRA: dict[str, list[tuple[str, str, str]]] = {
    "lambda_s 0.4 -> 0.2 (conf and default)": [
        ("trav/losses/refined.py", "lambda_s: float = 0.4,", "lambda_s: float = 0.2,")],
    "b_g over all points, not the footprint's": [
        ("trav/geometry/terrain.py", "b_slope = geometric_baseline(slope, in_footprint, tau)",
         "b_slope = geometric_baseline(slope, np.ones(len(slope), bool), tau)")],
}
