# @package _global_
# Table III: the labeling ablations of ours: full (ablation=none), w/o RP, w/o RS.
#   python -m trav.run table=labeling_ablation dataset=rellis dataset.root=/data/RELLIS-3D
# `none` stands for "no ablation": Hydra cannot sweep a group's null default, so
# conf/ablation/none.yaml is an option that changes nothing.
stages: [label]
table:
  world_seed: ${seed}   # a synthetic dataset's world follows the run's seed: seeds vary the world too
hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}_table_labeling_ablation
    subdir: ${hydra:job.num}_${hydra:runtime.choices.dataset}_s${seed}_${hydra:runtime.choices.ablation}
  sweeper:
    params:
      labeler: ours
      ablation: none,wo_rp,wo_rs
      seed: range(0,${table.seeds})   # table.seeds=N: each row N times, seeds 0..N-1
