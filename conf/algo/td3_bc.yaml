# TD3 + PER + a behaviour-cloning term towards the teacher's labels (the recipe of docs/learning.md),
# with the changes of a session-1 prototype ("V4": smaller exploration, n-step returns, a
# normalised actor objective, an action-magnitude penalty). Session 6 measured the first two
# against the paper's values over 3 seeds (docs/learning.md, "Session 6"): the paper's n = 1 and
# exploration 0.5 -> 0.3 each do as well alone, but together with the paper's reward offset they
# cost about 5 points, so the recipe keeps its own three values.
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
