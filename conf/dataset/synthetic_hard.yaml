# The synthetic world with every appearance trap on (docs/synthetic-world.md, "Appearance
# traps"): scenes where appearance alone fails, as on real robots. Everything not set here is
# conf/dataset/synthetic.yaml's (off-road by default; dataset.kind=urban|campus work too).
#   python -m trav.run dataset=synthetic_hard stages=[inspect]
defaults:
  - synthetic
  - _self_
name: synthetic_hard
num_sequences: 5
test_sequences: 2          # the two test sequences: one evening, one overcast (lighting: shift)
# cast shadows from trees, bushes, rocks, buildings and cars onto everything; soft edges over
# the sun's angular radius. Ours: 1 deg stands for the real sun's 0.27 deg plus the blur of
# leaves and sky light (at 0.27 deg a 3 m tree's penumbra is 3 cm, under a pixel here).
shadows: true
sun_radius_deg: 1.0
# shift: train sequences in midday sun, test sequences at evening (sun 6-14 deg, long shadows,
# exposure x1.25-1.45) and overcast (ambient only: faces lose their shading)
lighting: shift
# ground-looking blocks per 100 m (camo_rock, GT 0): under the overcast test light they keep
# no shading cue, so only geometry marks them
camouflage: 50.0
# patches of tall sparse grass per 100 m (tall_grass, GT 1, on and beside the trail): the
# LiDAR sees blades 0.2-0.5 m up, so geometry alone calls them obstacles
tall_grass: 12.0
traversable:
  urban: [road, tall_grass]
  offroad: [dirt, grass, mud, tall_grass]
  campus: [path, sidewalk, tall_grass]
