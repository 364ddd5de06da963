# Privileged state instead of the latent: [q, qd, x, xd, goal, obstacles]; for fast checks.
kind: state
vae_checkpoint: null
relative: true         # add goal - x and obstacle - x (per slot) to the state
obstacle_padding: zeros # empty obstacle slots: zeros (as the env writes them) | repeat (copies of a
                        # present obstacle: the same world, as a 3-obstacle policy has seen it; rmpl/obs.py)
obstacle_velocity: false  # append the obstacles' velocities (9) to the state (rpl_dynamic_state: true)
critic: same           # the critic reads "observation" (privileged already; rmpl/obs.py); privileged:
                       # the whole state, when obstacle_features hides part of it from the actor
obstacle_features: full  # full | position: the actor's obstacle slots without size and shape (a diagnostic) |
                         # clearance: the arm's clearance per link group in place of the slots (rmpl/obs.py)
readout: false         # vision only (conf/obs/vision.yaml)
readout_train: latent
readout_noise: 0.0
obstacle_noise: 0.0    # state only: train the actor on obstacle positions off by N(0, s^2) per episode (m)
actor_latent: true     # vision only
