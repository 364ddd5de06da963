# Composition root of every rmpl entry point (train, eval, pretrain).
# Experiments are `# @package _global_` deltas in experiment/ (the paper's A, B, C); pick one with
# experiment=NAME, and a recipe / perception with recipe=NAME perception=NAME.
defaults:
  - env: reach_avoid      # the scene, control and reward (docs/env.md)
  - obs: vision           # vision: the actor reads the image | state: privileged state
  - rmp: rpl              # the RMP tree (docs/rmpflow.md)
  - algo: td3             # TD3 with prioritized replay
  - trainer: default      # budgets, evaluations, checkpoints, the teacher's phases
  - collector: default    # envs per run
  - logger: csv           # csv | tensorboard
  - vision: vae           # the beta-VAE and its pretraining collection
  - eval: default         # rmpl.eval's scenes, trials and diagnostics
  - perception: set_cnn   # what the actor reads of the image (conf/perception/)
  - recipe: teacher       # how it learns (conf/recipe/: teacher, the recommended; paper)
  - _self_
  - experiment: null      # the paper's experiments (conf/experiment/)
  - debug: none           # smoke: tiny budgets, the same code path
  # sweeps run through joblib, one job per core (hydra.launcher.n_jobs=N to change); or
  # hydra/launcher=submitit_local | submitit_slurm (conf/hydra/launcher/, docs/scaling.md)
  - override hydra/launcher: joblib

name: default          # experiment name; every experiment file sets it
seed: 0                # the run's RNG streams and its training scenes (evaluation scenes are fixed: eval.scenes)
device: cpu            # cpu | cuda | cuda:N
threads: 1             # torch threads per job (sweeps run one job per core)
checkpoint: null       # eval: a checkpoint file to evaluate
run: null              # eval: a run directory to evaluate
policy: learned        # eval: learned | zero | random | heuristic | oracle
record: false          # eval: record every trial to Rerun (.rrd); the first failure is always recorded
eval_of: null          # eval: the training experiment whose runs are evaluated

hydra:
  job_logging:
    root:
      level: WARNING       # library INFO lines (absl, OpenGL) off the console; the run log keeps warnings
  job:
    chdir: false
    config:
      override_dirname:
        kv_sep: "="
        item_sep: ","
        exclude_keys: [experiment, checkpoint, run, record, hydra.launcher.n_jobs, trainer.progress, trainer.extend_from, threads, vision.num_threads]
  run:
    dir: outputs/${hydra:job.name}/${name}/${rmpl_job_dir:${oc.select:hydra.job.override_dirname,default},${run},${checkpoint},${oc.select:trainer.extend_from,null}}
  sweep:
    dir: sweeps/${name}
    subdir: ${rmpl_job_dir:${hydra.job.override_dirname},null,null,${oc.select:trainer.extend_from,null}}
