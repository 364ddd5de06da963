# @package _global_
# Experiment B variant (not in the paper): the actor reads the arm's clearance to the obstacle
# set per link group (obs.obstacle_features=clearance, rmpl/obs.py ClearanceFeatures) in place of
# the three obstacle slots, so a scene with 1 or 2 obstacles gives the same kind of input as the
# 3-obstacle training scenes (a minimum over the set: order and repeats do not change it). The
# critic, used only in training, reads the whole privileged state. Trained on 3 obstacles as B.
# Evaluate with: python -m rmpl.eval experiment=generalize_counts_state run=DIR
defaults:
  - rpl_multi_state
  - _self_
name: rpl_multi_clearance_state
obs:
  obstacle_features: clearance
  critic: privileged
