# @package _global_
# Experiment C (training): one obstacle, cuboid and sphere only.
defaults:
  - override /obs: vision
  - override /algo: td3_bc
  - override /trainer: demo
name: rpl_seen_shapes
env:
  num_obstacles: 1
  obstacle_shapes: [cuboid, sphere]
  dist_offset: 0.0
rmp:
  baseline: true
  action_scale: 1.0
  baseline_near_boost: 10.0  # near-goal metric boost (docs/learning.md; paper: 0)
