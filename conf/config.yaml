# trav's root config. Every plugin kind is a Hydra group named after its registry
# (trav/registry.py); an option file's name equals its registry key.
# Optional groups default to null, so choosing one never needs '+'.
defaults:
  - paths: default
  - dataset: synthetic
  - labeler: ours
  - segmenter: opencv       # weight-free stand-in for SAM; segmenter=sam segmenter.checkpoint=... for the paper's
  - features: effnet_lite0  # offline default; features=dinov2 features.weights=... for the paper's DINOv2
  - model: dual_stream
  - loss: refined
  - trainer: default
  - logger: csv
  - _self_
  # these three override anything above, so they come after _self_
  - experiment: null
  - ablation: null
  - table: null
  - override hydra/help: trav

# Stages run in this order: inspect | label | train | eval | predict | map (the default is the
# paper's pipeline: label the training split, train on the labels, evaluate on the test split's
# GT). predict: a checkpoint over a drive, GT and poses not needed (PNGs, figures, video, fps);
# map: the traversability elevation map along each drive (needs poses; paper Sec. IV-E).
# adapt: learn while driving (issue 21): a drive replayed as a stream, the network adapted
# online on its own labels, frozen vs adapting IoU over driven time (docs/online.md).
stages: [label, train, eval]

seed: 0             # drives network init and data order (the labels do not depend on it)

# table=...: every row runs with seeds 0..seeds-1 (a sweep over `seed`); the tables show
# mean ± std per column with the number of runs (experiments/tables.py). The labels are made
# once and shared through the label store, whose key holds no seed.
table:
  seeds: 1
  world_seed: 0            # the synthetic world's seed (dataset.seed); a table sweep sets it to ${seed},
                           # so table.seeds=N varies the world and the network together (issue 22)
  # world seeds (dataset.seed) 0..dev_world_seeds-1 may appear in reported tables; the labeler's
  # knobs are chosen on dev worlds of seed dev_world_seeds or more (python -m experiments.tune_labeler),
  # which refuses any lower seed: no knob is tuned on a world a table scores (issue 22)
  dev_world_seeds: 100

# Intra-op CPU threads per process (torch/OpenMP/MKL). auto: an exported OMP_NUM_THREADS, else
# the cores this process may use (os.sched_getaffinity) divided among the processes trav starts
# (parallel sweep jobs, DDP ranks), less one per DataLoader worker. Not in the paper: it keeps
# trav from slowing down several-fold beside other busy processes (trav/threads.py).
threads: auto
# How idle OpenMP threads wait (exported as OMP_WAIT_POLICY unless already set): passive = sleep,
# so a thread never spins for a core another process holds; default = the library's own policy
# (a short spin: 1.5x faster quiet training epochs here); auto = passive when other processes use
# half a core or more at start (a 0.2 s look at /proc/stat), else default (issue 24)
omp_wait_policy: auto

label:
  split: train        # which split's frames to label (the training data)
  shard: 0            # this process's shard ...
  num_shards: 1       # ... of this many (frame j goes to shard j % num_shards)
  overwrite: false    # relabel frames already in the store
  figures: 4          # Fig. 1/3-style pictures of this many frames (0: none)
  manifest_every: 20  # rewrite <store>/manifest.json every this many frames (a killed run leaves a true one)

train:
  image_size: [320, 192]   # [W, H] training resolution (frames are resized to it)
  batch_size: 4
  num_workers: 0
  lr: 1.0e-3               # paper: initial learning rate 0.001
  warmup_epochs: 1         # paper: one warm-up epoch, then cosine decay (per step)
  optimizer: adamw
  weight_decay: 1.0e-4
  sparse_dilation: 5       # px at image_size: dilation of the sparse LiDAR labels for the refined-loss mask (not in the paper; our choice)
  augment: true            # flip / crop / colour jitter, aligned across image and LiDAR
  crop_scale: [0.7, 1.0]   # random crop: its side is this fraction of the frame's (drawn uniformly), resized back (our choice)
  jitter: 0.2              # brightness, contrast, saturation: each scaled by 1 + U(-jitter, jitter) (our choice)
  pretrain_lidar:          # paper: the LiDAR encoder is pretrained on the sparse LiDAR labels
    enabled: true
    epochs: 2
  resume: null             # a checkpoint path: continue a killed run

eval:
  split: test
  image_size: ${train.image_size}
  batch_size: 4
  checkpoint: null         # null: this run's trained network (or <run>/checkpoints/last.ckpt)
  figures: 4               # prediction-beside-GT pictures (paper Fig. 5 style)
  bins: 1000               # threshold resolution of the best-F1 search
  per_class: true          # eval_classes.md: per-class traversable share, where frames have class images
  min_class_pixels: 1000   # eval_classes.md marks classes with fewer evaluated pixels as too few to judge (our choice)

predict:
  checkpoint: null         # null: this run's trained network (<run>/checkpoints/last.ckpt)
  split: test              # or dataset.sequences=[...]; a dataset without splits: all sequences
  threshold: null          # null: the best-F1 threshold the eval stage stored in the checkpoint, else 0.5
  device: auto             # auto | cpu | cuda | cuda:1 ...
  precision: "32"          # 32 | 16-mixed | bf16-mixed (autocast)
  figures: 2               # image | heat map | overlay pictures per sequence (0: none)
  video: true              # predictions/<seq>.mp4 of the overlays
  video_max_width: 1280    # px: wider cameras are downscaled in the video

inspect:
  split: all          # which split's frames to show
  num_frames: 4       # frames spread evenly over the split's sequences
  frames: null        # or an explicit list of "sequence:index" strings
  occlusion: true     # z-buffer visibility for the projected points
  bev:
    x_range: [-10.0, 40.0]   # metres, forward, in the base frame (calib T_base_lidar) or else the LiDAR frame
    y_range: [-25.0, 25.0]   # metres, left
    resolution: 0.2          # metres per BEV cell
  contact_sheet: 8    # frames on the GT contact sheet (0 disables)

map:                       # stages=[map]: traversability elevation map along each drive (trav/deploy/mapping.py)
  split: test              # which split's sequences to map (needs poses; frames without one are skipped)
  predictions: null        # folder of <seq>/<frame_id>.png from stages=[predict] (null: <run>/predictions)
  checkpoint: null         # where a PNG is missing the predictor runs: this, else predict.checkpoint, else <run>/checkpoints/last.ckpt
  semantic: true           # false: geometric layer only (no network)
  device: auto             # the map's torch device (auto: cuda if available)
  threshold: null          # traversable at fused value >= this (costmap free / occupied, map/iou); null: the
                           # network's best-F1 threshold stored by the eval stage in the checkpoint, else 0.5
  occlusion: true          # z-buffer the scan when sampling a prediction PNG at each point's pixel
  score: true              # synthetic world: score against the BEV ground truth (map/iou ...)
  max_pose_jump: 10.0      # m: a larger move of the base between two posed frames (a pose glitch, a gap)
                           # starts a new map segment, map/<seq>.1/ ..., with a warning (map/pose_jumps)
  grid:                    # TraversabilityMap's arguments
    size: 30.0             # m: side of the robot-centric square grid (issue 10: 30 m x 30 m)
    resolution: 0.1        # m per cell (issue 10: 0.1 m)
    noise_factor: 0.05     # point height variance = this * range^2 (elevation_mapping_cupy sensor_noise_factor)
    mahalanobis_thresh: 2.0  # Kalman gate in standard deviations (elevation_mapping_cupy mahalanobis_thresh)
    outlier_variance: 0.01   # m^2 added to a cell by a gated-out measurement (elevation_mapping_cupy outlier_variance)
    min_range: 0.5         # m: closer points are the robot itself (elevation_mapping_cupy min_valid_distance)
    max_height: 1.5        # m above the base: higher points (crowns, ceilings) are dropped ...
    ramp_slope: 0.3        # ... plus this per metre beyond ramp_start (elevation_mapping_cupy ramped_height_range_a)
    ramp_start: 1.0        # m (elevation_mapping_cupy ramped_height_range_b)
    geo_window: 1.0        # m: step/slope window, robot-sized (2 x dataset.footprint.radius r)
    min_window_cells: 4    # fewer observed cells in the window: no geometric value
    step: window           # window: max - min over geo_window (a robot centred on the cell: cells within half a window of
                           # an obstacle read as its step) | cell: the cell's height above the window's lowest cell (obstacles
                           # not widened; the robot's size left to the planner's inflation). Dev worlds (docs/deploy.md
                           # "What limits grass"), whole-drive geo IoU window -> cell: 88.8 -> 92.4, 86.5 -> 92.8, camouflage
                           # 85.5 -> 91.7, 80.5 -> 91.1, urban 51.9 -> 59.1, campus 25.2 -> 28.1, but geo FPR up on all six
                           # (6.2 -> 10.5, 9.0 -> 9.1, 5.0 -> 8.0, 4.1 -> 4.5, 61.6 -> 70.0, 89.7 -> 95.0): obstacle rims read
                           # free, so window stays the default
    c_step: ${oc.select:dataset.labeling.c_step,0.1}     # c_step: the labeler's (paper Sec. IV-C, per dataset)
    c_slope: ${oc.select:dataset.labeling.c_slope,0.15}  # c_slope
    w_step: ${oc.select:dataset.labeling.w_step,0.5}     # w_step
    w_slope: ${oc.select:dataset.labeling.w_slope,0.5}   # w_slope
    tau: ${oc.select:labeler.tau,80}                     # tau: percentile of step/slope under the robot = baseline b_g
    footprint_radius: ${oc.select:dataset.footprint.radius,0.5}  # r: the robot's footprint (the cells it drives over)
    # b_g (docs/deploy.md "The geometric layer's baseline"): a real LiDAR never sees the ground
    # under the robot (min range, its own body), so the labeler's rule (the footprint, which it
    # sees ahead) is taken looking back: driven = the tau-th percentile over the cells the robot
    # has driven over, as the map saw them before it got there; before there are
    # min_baseline_cells of them, ring = over the observed cells within ring_radius whose height
    # is within ring_height of the base's ground, the tau-th percentile mirrored from below the
    # median (2 q50 - q(100 - tau): the upper half, where obstacle flanks lie, unused). No rule: the
    # geometric layer is unknown (NaN), not 0. footprint: the cells under the robot now (the
    # first version's rule) | ring | zero: b_g = 0.
    # The numbers below (our choice) were chosen on synthetic dev worlds, never on the default
    # world's test drive or the RELLIS-3D frame that docs/deploy.md reports (measurements, not
    # tuning sets): python -m experiments.map_blind_zone --rellis /none --no-drive --frames 8
    # dataset.seed=1|2 dataset.num_sequences=1 dataset.test_sequences=1 [dataset.camouflage=50 |
    # dataset.kind=urban|campus] map.grid.baseline=ring map.grid.ring_*=... The off-road dev
    # worlds barely tell the ring's knobs apart (geo IoU of the first 8 frames within 1 point for
    # ring_radius 4-8 m, ring_height 0.2-0.5 m, a plain percentile of 30-80, all 7-12 points above
    # b_g = 0). A plain 80th percentile is best there by under 1 point, but takes in the obstacles
    # next to the robot: 0.18 m, a curb's height, beside the urban road, and twice the ground's
    # value among camouflage blocks (0.13-0.21 m with ring_height 0.3-0.5); the median stays at
    # the ground's own roughness (0.03 m urban, 0.06-0.07 m off-road) but is below the labeler's
    # percentile. The mirrored 80th percentile beat the median on the first 4 frames' IoU of all
    # six dev worlds (by 0.1-0.9 points) and stays near the ground (0.03-0.04 m urban, 0.07-0.10 m
    # off-road with blocks), so it is the ring's statistic, with ring_height 0.3.
    baseline: driven       # driven (falls back to ring) | ring | footprint | zero
    driven_radius: 1.0     # m: driven-over cells this close to the base give b_g (the footprint and the last ~0.5 m
                           # driven; dev worlds: whole-drive geo IoU 88.8 / 86.5 at 1 m, 88.8 / 86.4 at 2-3 m, 88.8 / 86.3
                           # at 5 m; a longer memory lags where the ground gets rougher)
    min_baseline_cells: 20 # a rule with fewer cells gives none (a quarter of a 0.5 m footprint's 78 cells)
    ring_radius: 6.0       # m: the ring rule's cells (past the blind zone: ~2-3 m synthetic, ~4 m RELLIS-3D's Ouster)
    ring_height: 0.3       # m: ... only those this close to the base's ground height (keeps bush and rock tops out)
    w_geo: 0.5             # fused = w_geo * geo + (1 - w_geo) * semantic (TravFusion-style weighted mean; our choice)

ros:                       # python -m trav.ros.node / trav.ros.play (docs/ros2.md); the node's ROS parameters default to these
  image_topic: /camera/image       # sensor_msgs/Image (image_type raw) or CompressedImage (compressed)
  image_type: raw                  # raw | compressed
  cloud_topic: /lidar/points       # sensor_msgs/PointCloud2, any field order, NaN no-returns allowed
  odom_topic: /odom                # nav_msgs/Odometry: the pose (no TF lookups)
  camera_info_topic: ""            # with calib empty: intrinsics from this CameraInfo, extrinsics from T_cam_lidar / T_base_lidar
  odom_frame: odom                 # frame id of the map outputs (the odometry's header.frame_id)
  base_frame: base_link            # the odometry's child_frame_id (the robot base of calib T_base_lidar)
  pair_tolerance: 0.05             # s: an image and a scan further apart are no pair (half a 10 Hz LiDAR sweep)
  odom_timeout: 0.5                # s (wall clock): how long a scan waits for odometry to reach its stamp; then no map update
  odom_history: 10.0               # s of odometry kept for interpolation
  time_jump: 1.0                   # s: odometry this far behind the newest = a restarted clock (a replayed bag): start afresh
  queue: 4                         # newest messages kept per input stream; older unprocessed images count as dropped
  map_rate: 2.0                    # Hz: ~/map and ~/elevation at most this often (0: after every update)
  diagnostics_rate: 1.0            # Hz of ~/diagnostics
  warn_every: 5.0                  # s: one warning per topic and problem at most this often (the rest are counted)
  publish_overlay: true            # ~/overlay (rgb8 image with the traversable pixels tinted)
  publish_points: true             # ~/points (the scan with a traversability field)
  # adapt:=true: an OnlineLearner in the node (docs/ros2.md "Learning while driving"); its other
  # knobs are the adapt: section's below (ROS parameters adapt_ring, adapt_steps_per_s, ...)
  adapt: false                     # learn while driving: label the frames, train, hand the predictor new weights
  adapt_labeler: ours              # conf/labeler/<name> (footprint: the cheap one; ours: the paper's, needs a segmenter + features)
  adapt_overrides: ""              # Hydra overrides for the labeler and its backends, space-separated
                                   # (e.g. "labeler.horizon_s=2 dataset.footprint.radius=0.4 segmenter=opencv")
  adapt_save: ""                   # write the adapted checkpoint here on shutdown (empty: not saved)
  player:                          # python -m trav.ros.play: frame ids of what it publishes
    camera_frame: camera
    lidar_frame: lidar
    odom_margin: 0.5               # s of odometry played before the first and after the last frame

adapt:                     # stages=[adapt]: learn while driving (trav/deploy/online.py, docs/online.md; issue 21)
  checkpoint: null         # the starting network (e.g. trained on another world); null: from scratch (model=..., seed)
  offline_checkpoint: null # the ceiling: a network trained offline on this world's labels; null: the one this run's
                           # stages=[label,train,adapt] trained, if any. With it: its IoUs and adapt/gap_closed
  split: train             # the drive: this split's sequences, replayed one after another as one stream
  held_out_split: test     # the held-out sequences of the same world (scored, never trained on)
  held_out_frames: 8       # held-out frames scored per evaluation, spread evenly (0: all)
  device: cpu              # where the predictor and the training copy run (auto | cpu | cuda ...)
  realtime: false          # false: simulated clock (results independent of the machine's speed);
                           # true: the drive replayed at camera rate, the learner on its background thread (real lag)
  ring: 64                 # frames kept waiting for their look-ahead (at 2 Hz: 32 s; must exceed the labeler's horizon)
  replay: 256              # labelled frames kept for training (each ~ 40 bytes per pixel at train.image_size)
  policy: fifo             # replay eviction: fifo (follows the scene) | reservoir (a uniform sample of the whole drive)
  batch_size: 4            # replay items per gradient step
  # AdamW, constant. Dev worlds (python -m experiments.adapt_shift offroad-campus|offroad-urban --seeds 100
  # --tag lrX adapt.lr=X, 93 steps in 124 s, adapt.threshold 0.5): mean dev gap closed 0.677 at 1e-4 (the first
  # value: a tenth of train.lr), 0.866 at 1e-3, 0.908 at 3e-3, 0.948 at 1e-2 (the grid's edge). 1e-2 was run on
  # the reported worlds and collapsed the adapting network on one of them (campus seed 1: held-out IoU 0.002), which
  # one dev seed per kind could not show; 1e-3 is the best dev value a factor of 10 below it (docs/online.md).
  # Chosen after seeing a reported world, said plainly: a stability call, not a score
  lr: 1.0e-3
  weight_decay: ${train.weight_decay}
  steps_per_s: 2.0         # gradient steps per second of drive (the compute budget; our choice)
  labels_per_s: null       # labels per second of drive (null: every frame once its look-ahead arrived)
  max_backlog_s: 5.0       # budget left unspent this many seconds of drive is dropped (a slow machine lags, no pile-up)
  publish_every: 10        # steps between two weight hand-overs to the predictor
  horizon_s: null          # look-ahead a frame waits for; null: the labeler's (labeler.horizon_s, else dataset.footprint)
  n_future: null           # ... in poses; null: the labeler's footprint n_future
  # the decision threshold of all three networks scored (frozen, adapting, offline); null: each its own
  # (the start network's best-F1 threshold, chosen on its own world's GT, also for the adapting copy).
  # 0.5: the refined loss's boundary; no network has a threshold chosen on this world, and a
  # start network's threshold stops fitting as it is fine-tuned (docs/online.md "On shifted worlds")
  threshold: 0.5
  report_at_s: [30, 60, 120]  # adapt/iou@<T>s: drive seconds the IoUs are reported at
  window_s: 10.0           # adapt/iou@<T>s on the drive: the live predictions of the frames in (T - window_s, T]
  eval_every_s: 10.0       # held-out IoU curve: one evaluation every this many seconds of drive
  figure: true             # figures/adapt_iou.png: IoU against driven time, frozen | adapting | offline

hydra:
  job:
    chdir: false
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra:job.num}   # the job's overrides are in <subdir>/.hydra/overrides.yaml
  callbacks:
    tables:  # every multirun ends with <sweep dir>/table_labeling.md / table_estimation.md
      _target_: experiments.callbacks.TablesCallback
