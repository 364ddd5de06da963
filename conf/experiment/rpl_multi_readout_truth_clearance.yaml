# @package _global_
# Experiment B with images (not in the paper): rpl_multi_readout_truth with the actor reading
# the arm's clearance to spheres at the readout's obstacle positions (obs.obstacle_features=
# clearance, rmpl/obs.py ClearanceFeatures) in place of the readout's slots: a minimum over the
# set, so duplicate slots (eval.readout=padded on 1-2 obstacles) cost nothing. Trained on the
# simulator's positions + the 2 cm per-episode offset, as the recipe. Evaluate with:
# python -m rmpl.eval experiment=generalize_counts_readout_truth eval.readout=padded run=DIR
defaults:
  - rpl_multi_readout_truth
  - _self_
name: rpl_multi_readout_truth_clearance
obs:
  obstacle_features: clearance
  clearance_radius: 0.06
