# @package _global_
# Beyond the paper (issue #8): rpl_single with moving obstacles, trained and evaluated on them.
# Every obstacle moves in a straight line at a speed drawn per episode from [0.02, 0.08] m/s in a
# uniform 3-D direction, bouncing off the workspace box (docs/env.md, "Moving obstacles").
defaults:
  - rpl_single
  - _self_
name: rpl_dynamic
env:
  obstacle_motion: linear
  obstacle_speed: [0.02, 0.08]
