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
delta_px: 15                 # delta: positives within this many px of a negative point are dropped (not in the paper; our choice), px at reference_width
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
max_range: 80.0              # m: points farther away get no geometric score
