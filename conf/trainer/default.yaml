total_steps: 100000        # env steps
warmup_steps: 2000         # random-residual steps before learning starts
demo_steps: 0              # demonstration steps seeded into the replay (0: none)
demonstrator: oracle       # oracle: classical RMPflow as a residual (rmpl/demo.py) | heuristic
bc_pretrain_updates: 0     # behaviour-cloning updates of the actor on the demos before RL
dagger_rounds: 0           # DAgger rounds after BC: the actor acts, the demonstrator labels
dagger_steps: null         # env steps per DAgger round (null: demo_steps / 2)
bc_batch_size: null        # batch of the BC pre-training updates (null: algo.batch_size)
label_online: false        # the demonstrator also labels every RL transition (BC on own states)
critic_warmup_updates: 0   # critic-only TD3 updates on the demonstrations before RL starts
demo_cap: null             # debug=smoke caps demo_steps / bc_pretrain_updates with these
bc_cap: null               # cap on bc_pretrain_updates and critic_warmup_updates (null: none; debug=smoke sets it)
eval_every: 10000          # env steps between deterministic evaluations
eval_episodes: 20          # episodes per periodic evaluation, on the fixed scenes of the eval group
checkpoint_every: 20       # episodes between checkpoints
record_every: 200          # episodes between Rerun recordings (0: off)
record_eval: true          # record the first episode of every evaluation
progress: true             # tqdm progress bars on the console (training, pretraining, evaluation)
extend_from: null          # a run directory to continue past its end (trainer.total_steps larger than it reached)
