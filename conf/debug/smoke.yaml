# @package _global_
# Tiny budgets, same code path: every entry point finishes in under a minute.
trainer:
  total_steps: 500         # > demo_cap + one DAgger round: the RL loop always runs
  warmup_steps: 100
  eval_every: 200
  eval_episodes: 2
  checkpoint_every: 2
  record_every: 2
  demo_cap: 100             # caps trainer.demo_steps (kept on when an experiment uses demos)
  bc_cap: 20                # caps trainer.bc_pretrain_updates
env:
  horizon: 60
eval:
  trials: 2
  archive: false            # a smoke number is never a result
obs:
  deploy:
    cnn: {scenes: 40, epochs: 1}
vision:
  dataset_size: 512
  episode_length: 16
  epochs: 1
algo:
  replay_size: 5000
