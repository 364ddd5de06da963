# @package _global_
# Experiment A: Vanilla Learning, rpl_single without the baseline RMP (the policy alone drives).
name: vl_single
env:
  num_obstacles: 1
  obstacle_shapes: [cuboid, sphere, cylinder]
rmp:
  baseline: false
