# @package _global_
# Experiment B with images (evaluation) of rpl_multi_readout_truth_clearance: its policies on 1, 2
# and 3 obstacles, reading the padded readout (z's readout refitted on 1-3 obstacles, empty slots
# labelled by ordered copies of present obstacles; not the paper's), which the clearance features
# need on fewer obstacles than slots. `python -m rmpl.eval experiment=generalize_counts_readout_clearance`
# evaluates every finished seed under sweeps/ or outputs/train/rpl_multi_readout_truth_clearance.
defaults:
  - rpl_multi_readout_truth_clearance
  - _self_
name: generalize_counts_readout_clearance
eval_of: rpl_multi_readout_truth_clearance
eval:
  obstacle_counts: [1, 2, 3]
  readout: padded
