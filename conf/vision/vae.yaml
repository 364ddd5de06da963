latent_dim: 16             # size of the VAE's latent z
beta_max: 1.0              # KL weight beta after the warm-up (1: a plain VAE)
anneal_steps: 1000         # Bowman-style KL warm-up (linear) from 0 to beta_max, in updates
epochs: 10                 # passes over the collection's training split
batch_size: 128            # images per VAE update (the paper's 128)
lr: 1.0e-3                 # Adam learning rate of the VAE (the paper's 1e-3)
# Reconstruction weighting (not in the paper; rmpl.vision.vae.pixel_weights): the goal and the
# obstacles are 10-60 of 4096 pixels, and a plain per-pixel loss leaves them out of z (held-out
# probe R^2 0.05). w = 1 + weight_scale on pixels whose colour saturation (max - min channel)
# exceeds weight_threshold (goal and obstacles; the arm is white, the floor grey), 1 elsewhere.
# recon_weight: none | saturation | background (|x - per-pixel median image| > threshold)
# | saturation_shadow (saturation, plus pixels darker than the median image: shadows).
# The paper's loss: vision.recon_weight=none.
recon_weight: saturation
weight_scale: 20.0         # w = 1 + weight_scale on the pixels recon_weight picks out
weight_threshold: 0.2      # saturation (max - min channel, 0..1) above which a pixel is picked out
free_bits: 0.0             # nats per latent dimension (Kingma et al. 2016); 0: the plain KL
num_threads: 2             # torch threads for training (not in the cache key); 1 on a busy machine (2 ran 4-6x slower there)
dataset_size: 30000        # images
episode_length: 20         # short Brownian episodes: many scenes
ou_theta: 0.15             # mean reversion per env step of the collection's Ornstein-Uhlenbeck residual
ou_sigma: 0.6              # noise std per env step of that process (the residual is clipped to [-1, 1])
# Position head (not in the paper; rmpl/vision/train_vae.py): lambda of a linear head from the
# latent mean to the collection's labels (goal and obstacle positions). 0: images alone (paper).
label_weight: 0.0
