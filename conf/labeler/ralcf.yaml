# RALCF baseline (Alamikkotervo et al. 2024; trav/labelers/ralcf.py): camera feature similarity
# + interpolated LiDAR geometry, fused by their mean, refined by a dense CRF. Needs features.
# Numbers are RALCF's own (github.com/eerik98/lidar-camera-road-autolabeling, params_kitti360.yaml, crf.py).
name: ralcf
camera_std: 0.5              # camera_label_std: exp(-((1 - s/max s)/std)^2)
height_std: 0.1              # height_label_std (m)
gradient_std: 0.05           # gradient_label_std (m)
# tau: the percentile of the footprint's step used as the gradient tolerance (our adaptation,
# RALCF has none). Chosen on dev worlds by experiments/tune_labeler.py (world seed 100 of
# off-road, urban, campus; docs/results.md "Knobs chosen on dev worlds"): 80 / 70 / 90 gave
# mean label IoU 85.07 / 85.05 / 85.09: the knob barely matters; the procedure keeps the best.
tau: 90
num_prompts: ${oc.select:dataset.labeling.num_prompts,25}  # footprint anchor points (score 1) for the interpolation
crf_iters: 10                # MAX_ITER
crf_pos_w: 3.0               # POS_W
crf_pos_xy_std: 5.0          # POS_XY_STD (px at reference_width)
crf_bi_w: 4.0                # Bi_W
crf_bi_xy_std: 25.0          # Bi_XY_STD (px at reference_width)
crf_bi_rgb_std: 3.0          # Bi_RGB_STD
crf_backend: auto            # pydensecrf (pip install pydensecrf2) when installed, else our torch mean-field
reference_width: 1408        # KITTI-360 image width, the resolution RALCF's CRF widths were set for
min_travel: 0.5
min_footprint_px: 20
occlusion: true
step_cell: 0.2
step_neighbourhood: 1
max_range: 80.0
