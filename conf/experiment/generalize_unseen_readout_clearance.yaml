# @package _global_
# Experiment C with images (evaluation) of rpl_seen_shapes_readout_truth_clearance: its policies
# on the unseen cylinder.
defaults:
  - rpl_seen_shapes_readout_truth_clearance
  - _self_
name: generalize_unseen_readout_clearance
eval_of: rpl_seen_shapes_readout_truth_clearance
env:
  obstacle_shapes: [cylinder]
