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
  action_scale: 1.0          # rad/s^2 per unit of the policy's action
  baseline_near_boost: 10.0  # M_b *= 1 + 10 exp(-d^2 / 2 l^2) near the goal (paper: 0)
algo:
  sigma_init: 0.3            # exploration noise std at the start of the RL phase
  sigma_end: 0.1             # exploration noise std after sigma_anneal_steps
  sigma_anneal_steps: 50000  # env steps over which the noise std anneals linearly
  n_step: 3                  # env steps per stored transition (n-step return)
  bc_weight: 1.0             # BC term towards the teacher's label
  actor_l2: 0.1              # mean(a^2) penalty in the actor loss (keeps the residual small)
  normalize_q: true          # actor loss -Q / mean|Q|
  q_weight_ramp: 30000       # env steps over which the actor's -Q term comes in
trainer:
  warmup_steps: 0            # random-residual steps before learning (0: the demonstrations stand in for them)
  demo_steps: 10000          # teacher demonstrations (they count in trainer.total_steps)
  bc_pretrain_updates: 3000  # BC updates of the actor after the demonstrations and after each DAgger round
  bc_batch_size: 256         # batch of those BC updates
  dagger_rounds: 2           # DAgger rounds after BC: the actor acts, the teacher labels
  dagger_steps: 10000        # env steps per DAgger round
  critic_warmup_updates: 10000 # critic-only TD3 updates on the demonstrations before RL
  label_online: true         # the teacher labels every RL transition for the BC term
