# @package _global_
# Experiment A with the VAE that meets the visual-latent issue's probe target (held-out linear
# probes R^2 0.94 goal / 0.91 single obstacle; docs/results.md, "Visual latent model"). Three
# deviations from the paper's perception, all in pretraining: shadows on (the depth cue), a
# linear position head on the latent trained with the VAE and then discarded (privileged labels
# in pretraining only; the policy reads z), and 10-step collection episodes (twice the scenes).
# `python -m rmpl.pretrain experiment=rpl_single_head` makes its VAE; training reuses it.
defaults:
  - rpl_single
  - _self_
name: rpl_single_head
env:
  shadows: true
vision:
  label_weight: 100.0
  episode_length: 10
