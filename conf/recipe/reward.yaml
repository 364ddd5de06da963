# @package _global_
# Reward alone, tuned (docs/method.md, "From reward alone"): the paper's TD3 + PER with no
# demonstrations, behaviour cloning, DAgger or teacher labels, and the recommended recipe's
# other changes: the near-goal boost, action bound 1, r_dist without the +0.75 offset, n = 3,
# exploration 0.3 -> 0.1. The paper's latent as the perception (perception=latent).
defaults:
  - override /perception: latent
env:
  dist_offset: 0.0           # r_dist = dist_slope * d (no positive reward for hovering)
rmp:
  action_scale: 1.0          # rad/s^2 per unit of action
  baseline_near_boost: 10.0  # M_b *= 1 + 10 exp(-d^2 / 2 l^2) near the goal
algo:
  sigma_init: 0.3            # exploration noise at the start of the RL phase
  sigma_end: 0.1
  sigma_anneal_steps: 50000
  n_step: 3                  # n-step returns
  bc_weight: 0.0             # no behaviour cloning
  actor_l2: 0.0
  normalize_q: false
  q_weight_ramp: 0
trainer:
  warmup_steps: 2000         # random-residual steps before learning
  demo_steps: 0              # no demonstrations
  bc_pretrain_updates: 0
  dagger_rounds: 0
  critic_warmup_updates: 0
  label_online: false        # no teacher labels
