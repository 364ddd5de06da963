# @package _global_
# The paper's method, Appendix A.2: TD3 + prioritized replay on the reward alone (no
# demonstrations, behaviour cloning, DAgger, teacher labels or near-goal boost), the paper's
# action bound, exploration, reward offset and n = 1, and the unsupervised beta-VAE's z as the
# actor's view of the scene (perception=latent).
defaults:
  - override /perception: latent
env:
  dist_offset: 0.75          # r_dist = dist_slope * d + 0.75
rmp:
  action_scale: 3.0          # rad/s^2 per unit of action
  baseline_near_boost: 0.0   # no near-goal boost of M_b
algo:
  sigma_init: 0.5            # exploration noise 0.5 -> 0.3 (the paper's)
  sigma_end: 0.3             # exploration noise std after the anneal (the paper's)
  sigma_anneal_steps: 100000 # env steps over which it anneals (the paper gives no length)
  n_step: 1                  # one-step TD
  bc_weight: 0.0             # no behaviour-cloning term
  actor_l2: 0.0              # no action penalty in the actor loss
  normalize_q: false         # actor loss -Q (TD3's)
  q_weight_ramp: 0           # the -Q term at full weight from the start
trainer:
  warmup_steps: 2000         # random-residual steps before learning starts
  demo_steps: 0              # no demonstrations
  bc_pretrain_updates: 0     # no BC pre-training
  dagger_rounds: 0           # no DAgger
  critic_warmup_updates: 0   # no critic warm-up
  label_online: false        # no teacher labels
