# @package _global_
# Experiment A (paper Sec. V-A): Residual Policy Learning, one obstacle of any shape.
#   python -m rmpl.train experiment=rpl_single seed=0..4               the recommended method
#   python -m rmpl.train experiment=rpl_single recipe=paper seed=0..4  the paper's method
name: rpl_single
env:
  num_obstacles: 1
  obstacle_shapes: [cuboid, sphere, cylinder]
rmp:
  baseline: true
