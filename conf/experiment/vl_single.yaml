# @package _global_
# Experiment A, Vanilla Learning: same as rpl_single but without the baseline RMP.
defaults:
  - override /obs: vision
  - override /algo: td3_bc
  - override /trainer: demo
name: vl_single
env:
  num_obstacles: 1
  obstacle_shapes: [cuboid, sphere, cylinder]
  dist_offset: 0.0
rmp:
  baseline: false
  action_scale: 1.0
# No ramp for VL (docs/learning.md, "The ramp"): with it VL reached 28% at 60k steps, without it
# 60% (one seed each), so VL keeps the session-2 recipe, its better setting.
trainer:
  critic_warmup_updates: 2000
algo:
  q_weight_ramp: 0
