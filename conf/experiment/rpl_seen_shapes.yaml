# @package _global_
# Experiment C (training): one obstacle, cuboids and spheres only; generalize_unseen evaluates
# the policy on the cylinder it never saw (neither did its VAE).
name: rpl_seen_shapes
env:
  num_obstacles: 1
  obstacle_shapes: [cuboid, sphere]
rmp:
  baseline: true
