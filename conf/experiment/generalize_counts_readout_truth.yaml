# @package _global_
# Experiment B (evaluation) of rpl_multi_readout_truth: its policies on 1, 2 and 3 obstacles,
# reading the 3-slot readout it trained with (on fewer obstacles the empty slots' readouts are
# whatever the linear map gives for those images: the generalisation being measured).
defaults:
  - rpl_multi_readout_truth
  - _self_
name: generalize_counts_readout_truth
eval_of: rpl_multi_readout_truth
eval:
  obstacle_counts: [1, 2, 3]
