# @package _global_
# The recommended perception: readout_clearance's actor, deployed on a CNN trained on the
# obstacle set (rmpl/perception/set_cnn.py; its conv stack starts from the run's VAE encoder)
# reading every image, as its numbers were measured (docs/method.md).
obs:
  readout: true              # a linear readout of z gives the goal (and, in training, the obstacles')
  readout_train: truth       # truth: the actor trains on the simulator's positions | latent: on the readout
  readout_noise: 0.02        # m per axis: a per-episode offset on those trained positions
  actor_latent: true         # the actor also reads z
  critic: privileged         # privileged: an asymmetric critic on the privileged state | same: the actor's input
  obstacle_features: clearance  # clearance: the arm's clearance per link group to the obstacle set | full: obstacle slots
  clearance_radius: 0.06     # m: the radius of the spheres at perceived positions
  deploy:
    source: set_cnn          # readout | padded | set_cnn: where the deployed positions come from
    hold: false              # true: hold the first image's positions (static obstacles only)
    depth_margin: 0.0        # m, perceived spheres stretched along the camera's ray
    cnn: {scenes: 40000, epochs: 10, seed: 1, init: vae}   # the set CNN's collection and fit (init: vae | fresh)
env:
  shadows: true              # shadows in the image (a depth cue)
vision:
  label_weight: 100.0        # lambda of a linear position head on the VAE in pretraining (0: images alone)
  episode_length: 10         # steps per collection episode
