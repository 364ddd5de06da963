# Demonstrations from the oracle residual, BC, two DAgger rounds, a critic warm-up, then TD3 with
# the oracle labelling every transition for the BC term (docs/learning.md, "The recipe"), and
# the actor's value term ramped in (algo.q_weight_ramp in algo/td3_bc.yaml).
defaults:
  - default
  - _self_
warmup_steps: 0
demo_steps: 10000
bc_pretrain_updates: 3000
bc_batch_size: 256
dagger_rounds: 2
dagger_steps: 10000
critic_warmup_updates: 10000   # session 3 (docs/learning.md, "The ramp"); session 2: 2000
label_online: true
total_steps: 100000
