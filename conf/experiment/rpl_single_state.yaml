# @package _global_
# Experiment A, Residual Policy Learning, privileged state: one obstacle, baseline RMP on. The
# deviations from the paper are those of rpl_single (docs/learning.md, "Session 5" and "Session 6").
defaults:
  - override /obs: state
  - override /algo: td3_bc
  - override /trainer: demo
name: rpl_single_state
env:
  num_obstacles: 1
  obstacle_shapes: [cuboid, sphere, cylinder]
  dist_offset: 0.0
rmp:
  baseline: true
  action_scale: 1.0
  baseline_near_boost: 10.0  # near-goal metric boost (docs/learning.md; paper: 0)
