# Metrics as CSV. The train stage writes one folder per training phase under the run's logs/:
# logs/pretrain_lidar/metrics.csv (LiDAR-encoder pretraining) and logs/train/metrics.csv
# (it sets save_dir, name and version; `name` below applies only when used elsewhere).
_target_: lightning.pytorch.loggers.CSVLogger
save_dir: logs
name: trav
