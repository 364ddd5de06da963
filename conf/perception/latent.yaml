# @package _global_
# The paper's perception: the actor reads z, the latent of the frozen unsupervised beta-VAE.
obs:
  readout: false             # no positions read off z
  readout_train: latent
  readout_noise: 0.0
  actor_latent: true
  critic: same               # the critic reads the actor's observation
  obstacle_features: full
  clearance_radius: 0.06
  deploy: {source: readout, hold: false, depth_margin: 0.0, cnn: {scenes: 40000, epochs: 10, seed: 1, init: vae}}
env:
  shadows: false
vision:
  label_weight: 0.0          # images alone
  episode_length: 20
