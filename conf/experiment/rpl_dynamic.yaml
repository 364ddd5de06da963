# @package _global_
# Beyond the paper: rpl_single with moving obstacles, trained and evaluated on them. Each obstacle
# moves in a straight line at a speed drawn per episode from [0.02, 0.08] m/s, bouncing off the
# workspace box (docs/env.md, "Moving obstacles"); the perception reads every image.
defaults:
  - rpl_single
  - _self_
name: rpl_dynamic
env:
  obstacle_motion: linear
  obstacle_speed: [0.02, 0.08]
