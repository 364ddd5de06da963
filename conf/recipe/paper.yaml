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
  baseline_near_boost: 0.0
algo:
  sigma_init: 0.5
  sigma_end: 0.3
  sigma_anneal_steps: 100000
  n_step: 1
  bc_weight: 0.0
  actor_l2: 0.0
  normalize_q: false
  q_weight_ramp: 0
trainer:
  warmup_steps: 2000
  demo_steps: 0
  bc_pretrain_updates: 0
  dagger_rounds: 0
  critic_warmup_updates: 0
  label_online: false
