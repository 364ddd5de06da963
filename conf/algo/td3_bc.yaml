# TD3 + PER with the changes a feasibility prototype on this machine found decisive (its "V4":
# smaller exploration, n-step returns, a behaviour-cloning term towards heuristic demonstrations,
# a normalised actor objective and an action-magnitude penalty). This project's own study has not
# confirmed them yet: see docs/learning.md for what was measured.
defaults:
  - td3
  - _self_
sigma_init: 0.3
sigma_end: 0.1
sigma_anneal_steps: 50000
n_step: 3
bc_weight: 1.0
actor_l2: 0.1
normalize_q: true
q_weight_ramp: 30000      # env steps over which the actor's -Q term comes in (docs/learning.md, "The ramp")
