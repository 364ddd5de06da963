# @package _global_
# Experiment B (training): three obstacles of any shape at all times; evaluated on 1, 2 and 3
# obstacles by generalize_counts. The paper trains on 10,000 episodes (~200k env steps).
name: rpl_multi
env:
  num_obstacles: 3
  obstacle_shapes: [cuboid, sphere, cylinder]
rmp:
  baseline: true
trainer:
  total_steps: 200000
