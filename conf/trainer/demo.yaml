# Demonstrations from the oracle residual, BC, two DAgger rounds, a critic warm-up, then TD3 with
# the oracle labelling every transition for the BC term (docs/learning.md, "The recipe").
defaults:
  - default
  - _self_
warmup_steps: 0
demo_steps: 10000
bc_pretrain_updates: 3000
bc_batch_size: 256
dagger_rounds: 2
dagger_steps: 10000
critic_warmup_updates: 2000
label_online: true
total_steps: 100000
