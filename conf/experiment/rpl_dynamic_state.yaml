# @package _global_
# Beyond the paper (issue #8): rpl_single_state with moving obstacles, trained and evaluated on them.
# Every obstacle moves in a straight line at a speed drawn per episode from [0.02, 0.08] m/s in a
# uniform 3-D direction, bouncing off the workspace box (docs/env.md, "Moving obstacles").
defaults:
  - rpl_single_state
  - _self_
name: rpl_dynamic_state
env:
  obstacle_motion: linear
  obstacle_speed: [0.02, 0.08]
obs:
  obstacle_velocity: true   # moving obstacles: the policy sees their velocities (docs/results.md)
