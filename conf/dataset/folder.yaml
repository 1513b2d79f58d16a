# trav's own drive format (docs/folder-format.md): convert any robot's drive into it.
name: folder
root: ???                    # required: dataset.root=/path/to/drive_root
split: null                  # null: <root>/splits.yaml; or {train: [...], test: [...]}
sequences: null              # restrict every split to these sequence folders
traversable_classes: null    # null: from <root>/classes.yaml
ignore_classes: null
max_pose_gap_s: 2.0          # s: frames inside a longer gap between poses get no pose (null: interpolate across any gap)
# The robot that recorded the drive (paper Sec. III-A-1). Not passed to the adapter.
footprint:
  sensor_height: 1.0         # h: LiDAR height above ground (m); calib.yaml lidar_height wins if set
  radius: 0.5                # r: footprint radius (m), about half the robot's width
  n_future: 100              # n: future trajectory poses projected into the current frame (n future LiDAR frames at 10 Hz)
  horizon_s: null            # optional cap in seconds, for trajectories logged at a high rate (e.g. 100 Hz odometry)
# Per-dataset labeling parameters (paper Sec. IV-C; campus values), read by conf/labeler/*.yaml.
labeling:
  c_step: 0.05               # c_step (m): step only (paper's KITTI-360 / campus setting)
  c_slope: 0.15              # unused (w_slope 0)
  w_step: 1.0                # w_step
  w_slope: 0.0               # w_slope
  num_prompts: 10            # K
