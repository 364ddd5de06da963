# @package _global_
# The recommended perception: readout_clearance's actor, deployed on a CNN trained on the
# obstacle set (rmpl/perception/set_cnn.py; its conv stack starts from the run's VAE encoder)
# reading the first image, held while the obstacles are static (every image when they move).
obs:
  readout: true
  readout_train: truth
  readout_noise: 0.02
  actor_latent: true
  critic: privileged
  obstacle_features: clearance
  clearance_radius: 0.06
  deploy:
    source: set_cnn          # readout | padded | set_cnn: where the deployed positions come from
    hold: true               # hold the first image's positions (static obstacles)
    depth_margin: 0.0        # m, perceived spheres stretched along the camera's ray
    cnn: {scenes: 40000, epochs: 10, seed: 1, init: vae}   # the set CNN's collection and fit
env:
  shadows: true
vision:
  label_weight: 100.0
  episode_length: 10
