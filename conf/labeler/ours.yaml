# The paper's automatic labeling (Sec. III-A; trav/labelers/ours.py). Keys are OursLabeler's
# keyword arguments; the run adds the segmenter, the features and the robot's footprint
# (h, r, n from dataset.footprint). Ablations: ablation=wo_rp | ablation=wo_rs.
name: ours
# Per-dataset values (paper Sec. IV-C) come from the dataset's `labeling:` block when it has one.
num_prompts: ${oc.select:dataset.labeling.num_prompts,25}  # K: positive and K negative FPS prompts (RELLIS-3D 25, KITTI-360/campus 10)
c_step: ${oc.select:dataset.labeling.c_step,0.1}           # c_step: step scale (m) (RELLIS-3D 0.1, KITTI-360/campus 0.05)
c_slope: ${oc.select:dataset.labeling.c_slope,0.15}        # c_slope: slope scale (rad) (RELLIS-3D 0.15)
w_step: ${oc.select:dataset.labeling.w_step,0.5}           # w_step (RELLIS-3D 0.5; KITTI-360/campus step only: 1.0)
w_slope: ${oc.select:dataset.labeling.w_slope,0.5}         # w_slope (RELLIS-3D 0.5; KITTI-360/campus 0.0)
tau: 80                      # tau: percentile of step/slope in the BEV footprint = baseline b_g
tau_pos: 0.9                 # tau_pos: T_geo above this -> positive candidate (T_geo normalised by w_step + w_slope)
tau_neg: 0.1                 # tau_neg: T_geo below this -> negative candidate
lambda_a: 0.8                # lambda_a: M_sem = M_DINO if |M_SAM| <= lambda_a |M_DINO|, else M_SAM & M_DINO
dilation_radius_px: 100      # dilation radius of M_SAM for negatives, px at reference_width (paper: 100 at 1920)
# delta: positives within this many px (at reference_width) of a negative point are dropped
# (the occlusion-edge filter; not in the paper, our choice). Chosen on dev worlds only by
# experiments/tune_labeler.py (docs/results.md, "Knobs chosen on dev worlds"), with step_rule
# point: grids 15,5,30 -> 91.5 / 91.5 / 92.0, 30,60,100 -> 92.0 / 92.0 / 92.2, 100,150,200 ->
# 92.2 / 91.6 / 91.0 (mean dev label IoU); a plateau from 30 to 100. Before: 15, not tuned.
delta_px: 100
reference_width: 1920        # image width the px values above are given for (RELLIS-3D); scaled by W / reference_width
refined_prompts: true        # RP: final SAM call with the refined prompts (false: footprint prompts only = w/o RP)
retrieval: lowest_negative_activation   # RS: M* = argmin mean activation over P- (highest_score = w/o RS)
multimask: true              # SAM's three candidates
# The similarity mask's threshold (a step the paper gives no number for; TADAP-style): the
# sim_quantile-th percentile of the footprint pixels' own similarity, times sim_margin. Chosen
# on dev worlds only (seeds 100, 101 of off-road, urban and campus; never a reported table's
# world) by experiments/tune_labeler.py, a coordinate search (docs/results.md, "Knobs chosen on
# dev worlds"): the grid sim_quantile=1,5,10 x sim_margin=0.9,0.8,1.0 (best 1 / 0.8, mean dev IoU
# 88.2, on the grid's edge), then sim_margin=0.8,0.7,0.6 and 0.6,0.5,0.4 at sim_quantile=1:
# 0.6 best (mean 90.3; 0.5: 90.1, 0.7: 89.7). Before: 1 / 0.9, chosen on the default world's GT.
sim_quantile: 1              # percentile (our choice, see above)
sim_margin: 0.6              # factor (our choice, see above)
min_travel: 0.5              # m: frames whose future poses stay closer than this are skipped ("no future motion")
min_footprint_px: 20         # frames with fewer footprint pixels in view are skipped
occlusion: true              # z-buffer the projected LiDAR points
step_cell: 0.2               # m: xy cell of the per-point step/slope neighbourhood
step_neighbourhood: 1        # cells: block half-width (3x3 cells = 0.6 m square)
# step of a point: "point" = its own height above the lowest point of its block, the paper's
# "step and slope directly on each point ... rather than on grid-level representations"
# (Sec. III-A-2); "block" = max - min z over the block, one value for every point of a cell
# (trav before issue 22: the ground beside a car took the car's step and became P-). A fix of
# a departure from the paper, not a tuned knob; on the dev worlds (seeds 100, 101) it moved the
# mean label IoU 90.3 -> 91.5 (off-road/urban/campus), 80.3 -> 84.0 (hard), and 38.6 -> 94.1
# with segmenter=oracle (python -m experiments.tune_labeler labeler=ours
# --grid labeler.step_rule=block,point --dev-seeds 100,101 --dev-kinds offroad,urban,campus;
# sim_margin rechecked with it: 0.6 / 0.5 / 0.7 -> 91.5 / 90.9 / 91.3, 0.6 kept).
step_rule: point
max_range: 80.0              # m: points farther away get no geometric score
