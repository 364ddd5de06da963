# @package _global_
# Experiment A, Residual Policy Learning: one obstacle, baseline RMP on. Deviations from the paper
# (docs/learning.md; not yet shown to learn here): action bound 1, r_dist without the +0.75
# offset, TD3+BC with demonstrations.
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
