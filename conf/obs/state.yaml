# Privileged state instead of the image: [q, qd, x, xd, goal, obstacles]; the perception's
# critic and obstacle_features still apply, its image-only settings do not.
kind: state                # state: the simulator's privileged state, no image | vision: the image
vae_checkpoint: null       # image only: ignored with kind=state
relative: true             # add goal - x and obstacle - x (per slot) to the state
obstacle_padding: zeros    # empty obstacle slots: zeros (as the env writes them) | repeat
obstacle_velocity: false   # append the obstacles' velocities (9) to the state
