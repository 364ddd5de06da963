# @package _global_
# z plus the goal and obstacle positions a linear readout of z gives (rmpl/perception/readout.py).
# The VAE sees shadows (a depth cue) and trains with a linear position head (privileged labels
# in pretraining only); the actor trains on the simulator's positions moved by a 2 cm
# per-episode offset and is deployed on the readout of every image; the critic, used only in
# training, reads the privileged state.
obs:
  readout: true
  readout_train: truth       # truth: train on the simulator's positions | latent: on the readout
  readout_noise: 0.02        # m per axis, a per-episode offset on those positions
  actor_latent: true         # the actor also reads z
  critic: privileged         # asymmetric critic on the privileged state
  obstacle_features: full    # obstacle slots
  clearance_radius: 0.06
  deploy: {source: readout, hold: false, depth_margin: 0.0, cnn: {scenes: 40000, epochs: 10, seed: 1, init: vae}}
env:
  shadows: true
vision:
  label_weight: 100.0        # lambda of the position head
  episode_length: 10
