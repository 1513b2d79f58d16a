app_name: trav
header: |
  trav: self-supervised traversability labeling and estimation (camera + LiDAR).

  Usage:
    python -m trav.run                                   # embedded default: synthetic world
    python -m trav.run stages=[inspect] dataset=rellis dataset.root=/data/RELLIS-3D
    python -m trav.run dataset=synthetic dataset.kind=urban
    python -m trav.run --cfg job --resolve               # print the composed config (paths resolved)
    python -m trav.run trainer.fast_dev_run=true         # smoke run: one batch in every stage
    python -m trav.run stages=[predict,map] predict.checkpoint=CKPT dataset=folder dataset.root=DRIVE
                                                         # deploy: predictions (no GT, no poses), then the map (poses)
    python -m trav.run stages=[adapt] adapt.checkpoint=CKPT   # learn while driving: frozen vs adapting IoU over driven time
    python -m trav.tools.export CKPT net.onnx --format onnx   # a self-contained network file

  Stages (stages=[...], run in this order): inspect | label | train | eval | predict | map | adapt
footer: |
  Outputs go to Hydra's run dir (hydra.run.dir=DIR): config.yaml, metrics.json, figures/, logs/.
  Errors are one line; HYDRA_FULL_ERROR=1 shows the traceback. threads=N sets CPU threads (default auto).
  Docs: README.md, docs/.
template: |
  ${hydra.help.header}
  == Config groups (choose with group=option) ==
  $APP_CONFIG_GROUPS
  == Composed config ==
  $CONFIG
  ${hydra.help.footer}
