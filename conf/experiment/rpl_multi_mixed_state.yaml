# @package _global_
# Experiment B variant (not in the paper): 1-3 obstacles per training episode (a uniform count),
# so the 1- and 2-obstacle scenes of the generalisation table are in the training distribution.
# Evaluate with: python -m rmpl.eval experiment=generalize_counts_state run=DIR
defaults:
  - rpl_multi_state
  - _self_
name: rpl_multi_mixed_state
env:
  num_obstacles: 3
  min_obstacles: 1
