# hydra/launcher=submitit_slurm: the sweep as one SLURM job array through submitit
# (hydra-submitit-launcher 1.2). Resources below are per job (one training run); override any of
# them on the command line, e.g. hydra.launcher.partition=gpu hydra.launcher.gpus_per_node=1.
# Logs, pickles and results: <sweep dir>/.submitit/<array id>_<index>/. This file replaces the
# plugin's config of the same name (same keys; rmpl's defaults). docs/scaling.md.
_target_: hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
# --- resources per job
partition: null            # sbatch --partition (null: the cluster's default)
cpus_per_task: 2           # sbatch --cpus-per-task: the env/renderer + torch (threads=1)
mem_gb: 8                  # sbatch --mem (GB): replay 300k transitions, renderer, torch
timeout_min: 720           # sbatch --time (minutes); 200k steps take ~2-4 h on one CPU core
gpus_per_node: null        # sbatch --gpus-per-node; with device=cuda set it to 1
array_parallelism: 30      # sbatch --array=0-N%30: jobs of the array running at once
max_num_timeout: 3         # requeues after a timeout/preemption; rmpl.train resumes from checkpoint.pt
signal_delay_s: 120        # USR2 this long before the time limit (submitit checkpoints and requeues)
# --- passed through to sbatch as they are (null: omitted)
qos: null
account: null
comment: null
constraint: null
exclude: null
gres: null
cpus_per_gpu: null
gpus_per_task: null
mem_per_gpu: null
mem_per_cpu: null
tasks_per_node: 1
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false
additional_parameters: {}  # other sbatch options, e.g. {mail-type: END, mail-user: me@lab.org}
setup: null                # shell lines run before srun, e.g. ["module load cuda/12.4", "source .venv/bin/activate"]
