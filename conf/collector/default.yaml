# Envs per run (docs/scaling.md, "Several envs per run"). num_envs = 1: the single-env loop of
# rmpl.train. num_envs = N > 1: the TD3 phase steps N envs in lock-step as one batch [N]
# (rmpl/parallel.py); demonstrations, DAgger and evaluations stay on one env in this process.
num_envs: 1         # envs the TD3 phase steps in lock-step (1: the single-env loop; at most 1000)
backend: parallel   # parallel: TorchRL ParallelEnv (a worker process per env) | serial: SerialEnv (all in this process)
