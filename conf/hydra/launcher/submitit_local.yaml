# hydra/launcher=submitit_local: every job of the sweep runs as its own local process through
# submitit (hydra-submitit-launcher 1.2), ALL AT ONCE (no parallelism limit: for a few jobs, or a
# machine with a core per job; joblib is the default local launcher). Logs, pickles and results:
# <sweep dir>/.submitit/<job id>/. This file replaces the plugin's config of the same name
# (same keys; rmpl's defaults). docs/scaling.md.
_target_: hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: 2880          # a full run takes hours; a job past this is signalled and requeued
cpus_per_task: 1           # informational for local jobs (threads=1: one core per job)
gpus_per_node: null        # null: jobs see no GPU (CUDA_VISIBLE_DEVICES=''); device=cuda needs 1
tasks_per_node: 1
mem_gb: null
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false
