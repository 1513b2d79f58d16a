# @package _global_
# Table I: automatic labeling, EVAA vs RALCF vs ours, against the dataset's GT.
#   python -m trav.run table=labeling                       # the synthetic default
#   python -m trav.run table=labeling dataset=kitti360 dataset.root=/data/KITTI-360
# A multirun (no -m needed); it ends with <sweep dir>/table_labeling.md (experiments/).
# More rows or datasets: add a sweep on the command line, e.g. 'dataset=rellis,kitti360'.
stages: [label]
table:
  world_seed: ${seed}   # a synthetic dataset's world follows the run's seed: seeds vary the world too
hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}_table_labeling
    subdir: ${hydra:job.num}_${hydra:runtime.choices.dataset}_s${seed}_${hydra:runtime.choices.labeler}
  sweeper:
    params:
      labeler: evaa,ralcf,ours
      seed: range(0,${table.seeds})   # table.seeds=N: each row N times, seeds 0..N-1
