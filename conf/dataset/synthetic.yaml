# trav's embedded procedural world (docs/synthetic-world.md): generated on first use into
# ${paths.cache_dir}/synthetic/<kind>-<hash>/ (about a minute on 2 cores) and reused after.
# It is written in the folder format, so it loads exactly like a real drive.
name: synthetic
root: ${paths.cache_dir}/synthetic
kind: offroad                # urban (KITTI-360-like) | offroad (RELLIS-3D-like) | campus
seed: ${table.world_seed}    # same seed + parameters -> byte-identical world (0; table sweeps: each run's seed)
num_sequences: 4
test_sequences: 1            # the last N sequences are the test split, the rest train
frames_per_sequence: 24      # rendered frames per sequence, one every frame_stride poses
frame_stride: 5              # of the 10 Hz trajectory -> frames at 2 Hz
rate: 10.0                   # Hz of the written trajectory (poses.txt)
future_seconds: 12.0         # drive after the last frame, so late frames have a footprint
speed: 1.5                   # m/s
image_size: [320, 192]       # [W, H]; paper-like: [960, 600]
hfov_deg: 80.0               # camera horizontal field of view (K is derived from it)
camera:
  offset: [0.15, 0.0, -0.3]  # camera position in the LiDAR frame (m, x fwd y left z up)
  pitch_deg: 10.0            # pitched down
  max_range: 60.0            # m; farther ground is haze, labelled void (ignore)
lidar:
  beams: 32                  # paper-like: 64
  vfov: [-25.0, 15.0]        # degrees, bottom and top beam
  azimuth_steps: 1024        # paper-like: 2048
  max_range: 60.0            # m
  range_noise: 0.02          # m, Gaussian along the beam
  dropout: 0.02              # random missing returns (water drops most of its returns too)
  min_range: 0.8             # m: no closer returns (the sensor's minimum range; part of the blind zone)
lidar_height: 1.0            # h: LiDAR above ground (m), written to calib.yaml
# The LiDAR's blind zone, as on a real robot (issue 25): the robot's own body, a box of
# [length, width, height] m standing on the ground under the LiDAR (which sits lidar_height up,
# on top of it), blocks the steep beams, so with lidar.min_range and the lowest beam's angle no
# ground within about 2.7 m ahead and 2.1 m aside is ever seen from where the robot stands.
# Sized to the robot that drives (wheelbase 0.8 m, track 0.6 m; footprint radius 0.5 m keeps
# 0.55 m clear). null: no body (the LiDAR sees down to its lowest beam).
robot_body: [1.1, 0.8, 0.8]
cell: 0.05                   # heightfield cell (m)
# Opt-in: low blocky obstacles (0.3-0.8 m, class camo_rock, GT 0) per 100 m of route, placed
# on and beside the drivable ground (never on the driven path) and textured exactly like the
# ground around them, so only geometry (LiDAR, shading) tells them. 0: off, world unchanged.
camouflage: 0.0
# Opt-in appearance traps (docs/synthetic-world.md; all on in dataset=synthetic_hard). Off,
# they leave the world byte-identical.
shadows: false               # cast shadows from every object onto everything
sun_radius_deg: 1.0          # the sun's angular radius (deg): shadow penumbra width (with shadows)
lighting: default            # default: random per sequence | shift: midday train, evening/overcast test
tall_grass: 0.0              # patches of tall grass (traversable, LiDAR blades 0.2-0.5 m up) per 100 m
# class -> traversability GT per kind (ontology in <world>/classes.yaml); the rest -> 0
traversable:
  urban: [road]
  offroad: [dirt, grass, mud]
  campus: [path, sidewalk]
ignore: [sky, void]          # -> 255
workers: 2                   # rendering processes
progress: true
split: null                  # null: the generated splits.yaml
sequences: null
traversable_classes: null    # null: traversable[kind]
ignore_classes: null
# The robot that drove (paper Sec. III-A-1). Not passed to the adapter.
footprint:
  sensor_height: 1.0         # h (calib.yaml lidar_height wins)
  radius: 0.5                # r: about half the robot's width (it keeps 0.55 m clear)
  n_future: 100              # n: future trajectory poses (10 s at 10 Hz)
  horizon_s: null            # optional cap in seconds
# Per-dataset labeling parameters (paper Sec. IV-C), chosen by kind: off-road takes the
# RELLIS-3D set, urban and campus the KITTI-360/Campus set. Not passed to the adapter.
labeling: ${.labeling_by_kind.${.kind}}
labeling_by_kind:
  offroad: {c_step: 0.1, c_slope: 0.15, w_step: 0.5, w_slope: 0.5, num_prompts: 25}   # RELLIS-3D
  urban: {c_step: 0.05, c_slope: 0.15, w_step: 1.0, w_slope: 0.0, num_prompts: 10}    # KITTI-360 (step only)
  campus: {c_step: 0.05, c_slope: 0.15, w_step: 1.0, w_slope: 0.0, num_prompts: 10}   # Campus (step only)
