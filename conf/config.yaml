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

# Stages run in this order: inspect | label | train | eval | predict (the default is the paper's
# pipeline: label the training split, train on the labels, evaluate on the test split's GT).
stages: [label, train, eval]

seed: 0             # drives network init and data order (the labels do not depend on it)

# table=...: every row runs with seeds 0..seeds-1 (a sweep over `seed`); the tables show
# mean ± std per column with the number of runs (experiments/tables.py). The labels are made
# once and shared through the label store, whose key holds no seed.
table:
  seeds: 1

# Intra-op CPU threads per process (torch/OpenMP/MKL). auto: an exported OMP_NUM_THREADS, else
# the cores this process may use (os.sched_getaffinity) divided among the processes trav starts
# (parallel sweep jobs, DDP ranks), less one per DataLoader worker. Not in the paper: it keeps
# trav from slowing down several-fold beside other busy processes (trav/threads.py).
threads: auto
# How idle OpenMP threads wait (exported as OMP_WAIT_POLICY unless already set): passive = sleep,
# so a thread never spins for a core another process holds; default = the library's own policy.
omp_wait_policy: passive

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
