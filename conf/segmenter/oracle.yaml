# An analysis tool, not a backend of the method: answers point prompts from the GT class image
# (trav/vision/oracle.py), so a label's quality depends on the labeling logic alone. Needs a
# dataset with per-pixel class images (the synthetic worlds, RELLIS-3D). Never a result.
name: oracle
connectivity: 4      # of the class image's connected components (the regions)
grow_px: 3           # px: candidate 2 takes in regions of a seed's class this close to the mask (crosses a 2-px gap)
single_index: 1      # candidate returned when multimask=False
noise:               # the degraded oracle (segmenter quality as a swept variable); 0: exact
  jitter_px: 0.0     # px: borders move by a smooth random field up to this
  merge: 0.0         # probability that a region merges with a random neighbour
  split: 0.0         # probability that a region is cut in two along a random line
  seed: 0            # with the frame's image: the same degradation of a frame in every run
