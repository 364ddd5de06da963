# @package _global_
# readout, with the actor reading the arm's clearance per link group to 6 cm spheres at the
# readout's obstacle positions in place of obstacle slots (a minimum over the set: order and
# count do not change its size), deployed with a 5 cm depth margin along the camera's ray.
obs:
  readout: true
  readout_train: truth
  readout_noise: 0.02
  actor_latent: true
  critic: privileged
  obstacle_features: clearance
  clearance_radius: 0.06     # m, the perceived spheres' radius
  deploy: {source: readout, hold: false, depth_margin: 0.05, cnn: {scenes: 40000, epochs: 10, seed: 1, init: vae}}
env:
  shadows: true
vision:
  label_weight: 100.0
  episode_length: 10
