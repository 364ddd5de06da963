# @package _global_
# Experiment C with images (not in the paper): rpl_seen_shapes_readout_truth with the actor
# reading the arm's clearance to a sphere at the readout's obstacle position
# (obs.obstacle_features=clearance, rmpl/obs.py ClearanceFeatures) in place of the readout's
# obstacle slot, as rpl_multi_readout_truth_clearance does for B: the actor's obstacle input no
# longer carries the shape it was trained on. Trained on cuboids and spheres; evaluate on the
# unseen cylinder with: python -m rmpl.eval experiment=generalize_unseen_readout_clearance
defaults:
  - rpl_seen_shapes_readout_truth
  - _self_
name: rpl_seen_shapes_readout_truth_clearance
obs:
  obstacle_features: clearance
  clearance_radius: 0.06
