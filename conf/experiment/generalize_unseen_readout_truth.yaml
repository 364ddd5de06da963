# @package _global_
# Experiment C (evaluation) of rpl_seen_shapes_readout_truth: its policies on the unseen cylinder,
# read through a VAE and a readout that never saw one.
defaults:
  - rpl_seen_shapes_readout_truth
  - _self_
name: generalize_unseen_readout_truth
eval_of: rpl_seen_shapes_readout_truth
env:
  obstacle_shapes: [cylinder]
