# @package _global_
# Table II: traversability estimation: label the train split, train, evaluate on the test GT.
#   python -m trav.run table=estimation dataset=kitti360 dataset.root=/data/KITTI-360
# Rows (conf/experiment/*.yaml, named EVAA, FtFoot, V-STRONG, ours by experiments/tables.py):
#   experiment=evaa_net  EVAA labels + image_only + L2/L1 loss
#   experiment=ftfoot    footprint labels + guide filter net + footprint loss
#   experiment=vstrong   EVAA (SAM) labels + embedding net + contrastive loss
#   experiment=ours      our labels + dual_stream + refined loss
# evaa_net and vstrong share one label store (same labeler and backends). Ends with
# <sweep dir>/table_estimation.md.
stages: [label, train, eval]
table:
  world_seed: ${seed}   # a synthetic dataset's world follows the run's seed: seeds vary the world too
hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}_table_estimation
    subdir: ${hydra:job.num}_${hydra:runtime.choices.dataset}_s${seed}_${hydra:runtime.choices.experiment}
  sweeper:
    params:
      experiment: evaa_net,ftfoot,vstrong,ours
      seed: range(0,${table.seeds})   # table.seeds=N: each row N times, seeds 0..N-1
