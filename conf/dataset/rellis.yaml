# RELLIS-3D (Jiang et al., ICRA 2021) exactly as its downloads unpack; see docs/datasets.md.
name: rellis
root: ${paths.data_dir}/RELLIS-3D   # the folder holding Rellis-3D/ (Rellis-3D/ itself also works)
calib_root: null             # folder holding the calibration download's Rellis_3D/<seq>/ (or <seq>/);
                             # always also tried: <seq> folder itself, Rellis_3D/ beside Rellis-3D/
split:                       # the paper's split (Sec. IV-A): 0,2,3,4 train/val, 1 test
  train: ["00000", "00002", "00003", "00004"]
  test: ["00001"]
sequences: null              # restrict every split to these sequence folders
traversable_classes: [dirt, grass, asphalt, concrete, mud, rubble]   # -> GT 1
ignore_classes: [sky, void]  # -> GT 255; every other class -> 0
dense_trajectory: true       # trajectory from every scan (times interpolated by scan index), not only imaged ones
rotate_lidar_180: true       # Ouster frame is x-backward; turn it into trav's x-forward LiDAR frame
base_height: ${.footprint.sensor_height}   # h: Ouster above ground -> calib T_base_lidar (x forward, z up, on the ground); null: none
# The robot that recorded the drive (paper Sec. III-A-1). Not passed to the adapter.
footprint:
  sensor_height: 1.2         # h: Ouster above ground on the Clearpath Warthog (ground at z~-1.2 m in the sample)
  radius: 0.7                # r: about half the Warthog's 1.38 m width
  n_future: 100              # n: future trajectory poses projected into the current frame (n future LiDAR frames at 10 Hz)
  horizon_s: null            # optional cap in seconds, for trajectories logged at a high rate (e.g. 100 Hz odometry)
# Per-dataset labeling parameters (paper Sec. IV-C), read by conf/labeler/*.yaml. Not passed to the adapter.
labeling:
  c_step: 0.1                # c_step (m): uneven off-road terrain
  c_slope: 0.15              # c_slope (rad)
  w_step: 0.5                # w_step
  w_slope: 0.5               # w_slope
  num_prompts: 25            # K positive and K negative prompts (high resolution, complex scenes)
