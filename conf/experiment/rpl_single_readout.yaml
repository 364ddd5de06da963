# @package _global_
# Experiment A with images, the best variant of this project (docs/results.md, "positions read
# off the latent"): rpl_single_head's VAE (shadows, a position head in pretraining, 10-step
# collection episodes), an asymmetric critic reading the privileged state, and the actor's
# observation extended by the goal and obstacle positions a linear readout of z gives, with
# their offsets from the end effector (rmpl/vision/readout.py). The actor sees only the image
# (through z) and its proprioception; privileged labels enter pretraining and the critic only.
defaults:
  - rpl_single_head
  - _self_
name: rpl_single_readout
obs:
  critic: privileged
  readout: true
