# KITTI-360 (Liao et al., TPAMI 2022) as published; see docs/datasets.md.
name: kitti360
root: ${paths.data_dir}/KITTI-360   # holds data_2d_raw/, data_3d_raw/, data_poses/, calibration/, ...
calib_root: null             # folder with calib_cam_to_pose.txt, calib_cam_to_velo.txt, perspective.txt;
                             # <root>/calibration is always tried (after it)
split:                       # the paper's split (Sec. IV-A): drives 0,2-7 train/val, 9,10 test
  train:
    - 2013_05_28_drive_0000_sync
    - 2013_05_28_drive_0002_sync
    - 2013_05_28_drive_0003_sync
    - 2013_05_28_drive_0004_sync
    - 2013_05_28_drive_0005_sync
    - 2013_05_28_drive_0006_sync
    - 2013_05_28_drive_0007_sync
  test:
    - 2013_05_28_drive_0009_sync
    - 2013_05_28_drive_0010_sync
sequences: null              # restrict every split to these drive folders
traversable_classes: [road]  # -> GT 1 (KITTI-360 label names, see docs/datasets.md)
ignore_classes: [unlabeled, ego vehicle, rectification border, out of roi, sky]   # -> GT 255
frame_rate: 10.0             # Hz, for timestamps = frame / rate when a drive has no timestamps.txt
max_pose_gap_s: null         # s: frames inside a longer gap between posed frames get no pose; null interpolates
                             # across any gap (KITTI-360 drops the poses of standstills, so most gaps are those)
# The robot that recorded the drive (paper Sec. III-A-1). Not passed to the adapter.
footprint:
  sensor_height: 1.73        # h: Velodyne HDL-64E above ground on the KITTI station wagon
  radius: 0.9                # r: about half the car's width
  n_future: 100              # n: future trajectory poses projected into the current frame (n future LiDAR frames at 10 Hz)
  horizon_s: null            # optional cap in seconds, for trajectories logged at a high rate (e.g. 100 Hz odometry)
# Per-dataset labeling parameters (paper Sec. IV-C), read by conf/labeler/*.yaml. Not passed to the adapter.
labeling:
  c_step: 0.05               # c_step (m): step only, to catch low obstacles (kerbs)
  c_slope: 0.15              # unused (w_slope 0)
  w_step: 1.0                # w_step: the step alone (T_geo is normalised by w_step + w_slope)
  w_slope: 0.0               # w_slope: slope not considered
  num_prompts: 10            # K
