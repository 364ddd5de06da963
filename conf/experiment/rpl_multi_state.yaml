# @package _global_
# Experiment B: three obstacles at all times during training.
defaults:
  - override /obs: state
  - override /algo: td3_bc
  - override /trainer: demo
name: rpl_multi_state
env:
  num_obstacles: 3
  obstacle_shapes: [cuboid, sphere, cylinder]
  dist_offset: 0.0
rmp:
  baseline: true
  action_scale: 1.0
  baseline_near_boost: 10.0  # near-goal metric boost (docs/learning.md; paper: 0)
obs:
  obstacle_padding: repeat  # 1-2 obstacle scenes as 3 slots with repeats (docs/learning.md)
trainer:
  total_steps: 400000
