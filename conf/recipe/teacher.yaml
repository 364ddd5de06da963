# @package _global_
# The recommended recipe (docs/method.md): the paper's residual TD3 + PER, taught by a
# privileged teacher in training only (classical RMPflow with its collision leaf on the true
# obstacles). 10k steps of teacher demonstrations, behaviour cloning, two DAgger rounds, a critic
# warm-up, then TD3 + BC with the teacher labelling every transition and the actor's value term
# ramped in; the baseline's near-goal metric boost; action bound 1. The deployed policy reads
# only the image and proprioception.
env:
  dist_offset: 0.0           # r_dist without the paper's +0.75 (no positive reward for hovering)
rmp:
  action_scale: 1.0
  baseline_near_boost: 10.0  # M_b *= 1 + 10 exp(-d^2 / 2 l^2) near the goal (paper: 0)
algo:
  sigma_init: 0.3
  sigma_end: 0.1
  sigma_anneal_steps: 50000
  n_step: 3
  bc_weight: 1.0             # BC term towards the teacher's label
  actor_l2: 0.1
  normalize_q: true          # actor loss -Q / mean|Q|
  q_weight_ramp: 30000       # env steps over which the actor's -Q term comes in
trainer:
  warmup_steps: 0
  demo_steps: 10000          # teacher demonstrations (they count in trainer.total_steps)
  bc_pretrain_updates: 3000
  bc_batch_size: 256
  dagger_rounds: 2
  dagger_steps: 10000
  critic_warmup_updates: 10000
  label_online: true         # the teacher labels every RL transition for the BC term
