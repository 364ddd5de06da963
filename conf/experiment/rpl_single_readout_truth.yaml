# @package _global_
# rpl_single_readout, but the actor *trains* on the simulator's goal and obstacle positions, each
# moved by a per-episode offset N(0, 2 cm^2) per axis (the readout's error is mostly such a
# per-scene bias, docs/learning.md "Session 10"), and is evaluated -- deployed -- on the positions
# the linear readout of z gives. Privileged information enters pretraining, the critic and the
# training input; the evaluated policy sees only the image (z and the readout of z) and its
# proprioception. Not the paper's.
defaults:
  - rpl_single_readout
  - _self_
name: rpl_single_readout_truth
obs:
  readout_train: truth
  readout_noise: 0.02
