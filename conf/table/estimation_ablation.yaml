# @package _global_
# Table IV: the network ablations (the paper: on RELLIS-3D): full (ablation=none),
# w/o LiDAR branch (wo_lidar), w/o refined loss (wo_refined_loss), all on our labels.
#   python -m trav.run table=estimation_ablation dataset=rellis dataset.root=/data/RELLIS-3D
# `none` stands for "no ablation" (Hydra cannot sweep the null default; conf/ablation/none.yaml).
# The jobs share one label store: the first labels the train split, the others reuse it.
stages: [label, train, eval]
table:
  world_seed: ${seed}   # a synthetic dataset's world follows the run's seed: seeds vary the world too
hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}_table_estimation_ablation
    subdir: ${hydra:job.num}_${hydra:runtime.choices.dataset}_s${seed}_${hydra:runtime.choices.ablation}
  sweeper:
    params:
      labeler: ours
      ablation: none,wo_lidar,wo_refined_loss
      seed: range(0,${table.seeds})   # table.seeds=N: each row N times, seeds 0..N-1
