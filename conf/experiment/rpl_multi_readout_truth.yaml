# @package _global_
# Experiment B (training) with the session-10 recipe of Experiment A (rpl_single_readout_truth):
# the head VAE (shadows, a position head in pretraining, 10-step collection episodes; the same
# cached VAE as Experiment A's, whose collection already cycles through 1-3 obstacles of all three
# shapes), the asymmetric critic, and the actor trained on the simulator's goal and three
# obstacle positions moved by a per-episode offset of 2 cm per axis, deployed on the linear
# readout of z (one readout slot per obstacle bin along the start-goal segment, fitted on the
# 3-obstacle images). `python -m rmpl.eval experiment=generalize_counts_readout_truth`
# evaluates it on 1, 2 and 3 obstacles. Not the paper's.
defaults:
  - rpl_multi
  - _self_
name: rpl_multi_readout_truth
env:
  shadows: true
vision:
  label_weight: 100.0
  episode_length: 10
obs:
  critic: privileged
  readout: true
  readout_train: truth
  readout_noise: 0.02
