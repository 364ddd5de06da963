# @package _global_
# Experiment C (training) with the session-10 recipe of Experiment A (rpl_single_readout_truth):
# the head VAE (shadows, a position head in pretraining, 10-step collection episodes), pretrained
# on cuboids and spheres only; the asymmetric critic; the actor trained on the simulator's goal
# and obstacle positions moved by a per-episode offset of 2 cm per axis and evaluated on the
# linear readout of z, fitted on the seen shapes (docs/results.md, "Experiment C with images").
# `python -m rmpl.eval experiment=generalize_unseen_readout_truth` evaluates it on the cylinder.
# Not the paper's.
defaults:
  - rpl_seen_shapes
  - _self_
name: rpl_seen_shapes_readout_truth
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
