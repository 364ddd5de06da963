# @package _global_
# Experiment A, Residual Policy Learning: one obstacle, baseline RMP on. Deviations from the paper,
# each measured over 3 seeds in docs/learning.md ("Session 5", "Session 6"): the near-goal boost,
# teacher demonstrations, DAgger and online labels (TD3+BC), the ramp, action bound 1; r_dist
# without the +0.75 offset, n = 3 and exploration 0.3 -> 0.1: neutral one at a time, about 5
# points together.
defaults:
  - override /obs: vision
  - override /algo: td3_bc
  - override /trainer: demo
name: rpl_single
env:
  num_obstacles: 1
  obstacle_shapes: [cuboid, sphere, cylinder]
  dist_offset: 0.0
rmp:
  baseline: true
  action_scale: 1.0
  baseline_near_boost: 10.0  # near-goal metric boost (docs/learning.md; paper: 0)
