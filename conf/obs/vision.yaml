# s = [q, qd, x, xd, z]: the paper's policy input, z from the frozen beta-VAE encoder.
kind: vision
vae_checkpoint: null   # null: reuse a cached VAE with matching settings, or pretrain one first
relative: false
readout: false         # true: add the goal and obstacle positions a linear readout of z gives, and
                       # their offsets from the end effector (rmpl/vision/readout.py; not the paper)
readout_train: latent  # latent: the actor trains on the readout, as deployed | truth: on the
                       # simulator's positions (evaluation still reads the readout; not the paper)
readout_noise: 0.0     # truth only: a per-episode offset, m per axis, on each trained position
obstacle_noise: 0.0    # state only: train the actor on obstacle positions off by N(0, s^2) per episode (m)
actor_latent: true     # false (needs readout): the actor reads the readout's positions, not z
critic: same           # same: the critic reads the actor's observation (the paper) | privileged:
                       # an asymmetric critic reading the privileged state (rmpl/obs.py; not the paper)
obstacle_padding: zeros  # only for the privileged critic's state (conf/obs/state.yaml)
obstacle_velocity: false
obstacle_features: full  # full | clearance (needs readout): the arm's clearance to spheres at the
                         # readout's positions in place of its slots (rmpl/obs.py; not the paper)
clearance_radius: 0.06   # m: those spheres' radius (the readout gives no size)
