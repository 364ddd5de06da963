# s = [q, qd, x, xd, z, ...]: the actor's input from the image; the perception group says what
# it holds beyond z.
kind: vision               # vision: the actor reads the image (z and the perception's extras) | state: privileged state
vae_checkpoint: null       # null: reuse a cached VAE with matching settings, or pretrain one first
relative: false            # add goal - x and obstacle - x (state only)
obstacle_padding: zeros    # empty obstacle slots of the privileged critic's state: zeros | repeat
obstacle_velocity: false   # append the obstacles' velocities (state only)
