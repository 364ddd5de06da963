"""Sweeps through the Hydra launchers, as real subprocesses (debug=smoke, obs=state).

joblib (the default, one job per core), submitit_local, and submitit_slurm against a fake
``sbatch``/``srun``/``sacct`` on PATH (no cluster here: the array runs locally; what is checked is
the sbatch script rmpl's config makes and that the jobs run and land in sweeps/). Single-run
resume/skip/determinism are in tests/test_train.py; these check them through a launcher.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parent.parent
CONF = str(ROOT / "conf")
SWEEP = [
    sys.executable, "-m", "rmpl.train", "experiment=rpl_single", "obs=state", "debug=smoke",
    "trainer.progress=false", "trainer.checkpoint_every=1", "seed=0..1",
]  # fmt: skip
RMPL_FILES = (
    "finished",
    "checkpoint.pt",
    "best.pt",
    "episodes.jsonl",
    "evals.jsonl",
    "config.yaml",
)


def _run(cmd, cwd, env=None, timeout=300):
    p = subprocess.run(
        cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout,
        env={**os.environ, **(env or {})},
    )  # fmt: skip
    return p, p.stdout + p.stderr


def _jobs(root: Path) -> dict[int, Path]:
    """seed -> job dir of the sweep of rpl_single obs=state under ``root``/sweeps."""
    base = root / "sweeps" / "rpl_single"
    return {int(d.name.split("seed=")[1].split(",")[0]): d for d in base.glob("*seed=*")}


def _rows(d: Path, name: str) -> list[dict]:
    return [json.loads(x) for x in (d / name).read_text().splitlines()]


def _stamp(d: Path) -> dict:
    return {
        str(f.relative_to(d)): (f.stat().st_mtime_ns, f.stat().st_size)
        for f in d.rglob("*")
        if f.is_file()
        and ".hydra" not in f.parts  # Hydra rewrites its own record of every job it starts
        and (f.name in RMPL_FILES or "logs" in f.parts or "replay_" in str(f))
    }


@pytest.fixture(scope="module")
def joblib_sweep(tmp_path_factory):
    """Two jobs through hydra/launcher=joblib (the default), run once for the module."""
    root = tmp_path_factory.mktemp("joblib")
    p, out = _run([*SWEEP, "hydra/launcher=joblib"], root)
    assert p.returncode == 0, out
    return root, out


@pytest.mark.slow
def test_joblib_sweep_lands_in_sweeps_and_a_rerun_does_no_work(joblib_sweep):
    root, out = joblib_sweep
    assert "Joblib.Parallel" in out and "is launching 2 jobs" in out
    jobs = _jobs(root)
    assert sorted(jobs) == [0, 1]
    for seed, d in jobs.items():
        assert d.name == f"debug=smoke,obs=state,seed={seed},trainer.checkpoint_every=1"
        for f in ("finished", "checkpoint.pt", "episodes.jsonl", "evals.jsonl", "config.yaml"):
            assert (d / f).exists(), (d, f)
        assert f"\nseed: {seed}\n" in (d / "config.yaml").read_text()
        assert json.loads((d / "finished").read_text())["step"] >= 300
    assert (root / "sweeps" / "rpl_single" / "multirun.yaml").exists()
    assert _rows(jobs[0], "episodes.jsonl") != _rows(jobs[1], "episodes.jsonl")
    before = {s: _stamp(d) for s, d in jobs.items()}
    p, out = _run([*SWEEP, "hydra/launcher=joblib"], root)
    assert p.returncode == 0, out
    assert out.count("is finished; nothing to do") == 2, out
    assert {s: _stamp(d) for s, d in jobs.items()} == before  # not one rmpl file touched


@pytest.mark.slow
def test_killed_submitit_sweep_resumes_exactly(joblib_sweep, tmp_path):
    """SIGKILL the whole submitit_local sweep (launcher, controllers, jobs) once every job has a
    checkpoint; the same command again resumes the jobs it cut off (and skips one that had
    already finished: on a loaded machine one job can start seconds after the other), and every
    job ends exactly as the uninterrupted joblib sweep did. (A job killed before its first
    checkpoint: see test_a_job_killed_before_its_first_checkpoint_restarts_clean.)"""
    cmd = [*SWEEP, "hydra/launcher=submitit_local"]
    with (tmp_path / "first.log").open("w") as log:
        p = subprocess.Popen(cmd, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT,
                             start_new_session=True)  # fmt: skip
        deadline = time.time() + 300
        # a fixed depth: rglob would walk into replay folders that a checkpoint is replacing
        while len(list((tmp_path / "sweeps").glob("rpl_single/*/checkpoint.pt"))) < 2:
            assert p.poll() is None, (tmp_path / "first.log").read_text()
            assert time.time() < deadline
            time.sleep(0.05)
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    jobs = _jobs(tmp_path)
    cut = [d for d in jobs.values() if not (d / "finished").exists()]
    assert len(jobs) == 2 and cut  # the job that wrote the second checkpoint was still running
    p, out = _run(cmd, tmp_path)
    assert p.returncode == 0, out
    assert "Submitit 'local' sweep output dir : sweeps/rpl_single" in out
    logs = "".join(f.read_text() for f in (tmp_path / "sweeps").rglob(".submitit/*/*_log.out"))
    assert logs.count("[rmpl.train] resumed") == len(cut), logs
    assert logs.count("is finished; nothing to do") == 2 - len(cut), logs
    ref = _jobs(joblib_sweep[0])
    jobs = _jobs(tmp_path)
    assert sorted(jobs) == [0, 1]
    for seed, d in jobs.items():
        assert (d / "finished").exists()
        assert _rows(d, "episodes.jsonl") == _rows(ref[seed], "episodes.jsonl"), seed
        assert _rows(d, "evals.jsonl") == _rows(ref[seed], "evals.jsonl"), seed


@pytest.mark.slow  # the joblib_sweep fixture (two real jobs)
def test_a_job_killed_before_its_first_checkpoint_restarts_clean(joblib_sweep, tmp_path):
    """A sweep job killed after its first episode but before its first checkpoint: rerun, it
    starts over and must end as the uninterrupted job did (in process: same config as SWEEP)."""
    from rmpl.train import train

    ref = _jobs(joblib_sweep[0])[0]
    first = (ref / "episodes.jsonl").read_text().splitlines()[0]
    (tmp_path / "episodes.jsonl").write_text(first + "\n")
    overrides = [a.replace("seed=0..1", "seed=0") for a in SWEEP[3:]]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    train(cfg, tmp_path)
    assert _rows(tmp_path, "episodes.jsonl") == _rows(ref, "episodes.jsonl")


def test_a_bad_setting_in_any_job_stops_the_sweep_before_it_launches(tmp_path):
    p, out = _run([*SWEEP, "env.num_obstacles=1,4", "hydra/launcher=submitit_local"], tmp_path)
    assert p.returncode == 2, out
    err = [ln for ln in out.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "env.num_obstacles=4" in err[0], out
    assert "Traceback" not in out and not (tmp_path / "sweeps").exists()


@pytest.mark.filterwarnings(r"ignore:\s*'hydra/launcher/submitit_\w+' is validated:UserWarning")
def test_launcher_configs_carry_rmpls_resources():
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        slurm = compose("config", overrides=["hydra/launcher=submitit_slurm"],
                        return_hydra_config=True).hydra.launcher  # fmt: skip
        local = compose("config", overrides=["hydra/launcher=submitit_local"],
                        return_hydra_config=True).hydra.launcher  # fmt: skip
        default = compose("config", return_hydra_config=True).hydra.launcher
    assert slurm._target_.endswith("SlurmLauncher") and local._target_.endswith("LocalLauncher")
    assert (slurm.cpus_per_task, slurm.mem_gb, slurm.timeout_min) == (2, 8, 720)
    assert slurm.array_parallelism == 30 and slurm.max_num_timeout == 3
    assert slurm.partition is None and slurm.gpus_per_node is None
    assert local.timeout_min == 2880
    assert default._target_.endswith("JoblibLauncher") and default.n_jobs == -1


FAKE_SBATCH = r"""#!/bin/bash
# fake sbatch: keeps the script, runs its array tasks here in the background, prints a job id
script="$1"; cp "$script" "$FAKE_SLURM/job.sh"; jid=4242
read -r lo hi < <(sed -n 's/^#SBATCH --array=\([0-9]*\)-\([0-9]*\).*/\1 \2/p' "$script")
folder=$(sed -n 's/.*submitit.core._submit \(.*\)$/\1/p' "$script")
for i in $(seq "$lo" "$hi"); do
  (
    d="${folder//%j/${jid}_$i}"
    while [ ! -e "$d/${jid}_${i}_submitted.pkl" ]; do sleep 0.1; done
    export SLURM_JOB_ID=$((jid + 1 + i)) SLURM_ARRAY_JOB_ID=$jid SLURM_ARRAY_TASK_ID=$i \
      SLURM_NTASKS=1 SLURM_PROCID=0 SLURM_LOCALID=0 SLURM_NODEID=0 SLURM_JOB_NUM_NODES=1 \
      SLURM_JOB_NODELIST=fake
    bash "$script"
  ) >/dev/null 2>&1 &
done
echo "Submitted batch job $jid"
"""
FAKE_SRUN = r"""#!/bin/bash
# fake srun: the --output/--error files (%A %a %t expanded), then the command
while [[ "$1" == --* ]]; do
  case "$1" in --output) out="$2"; shift 2;; --error) err="$2"; shift 2;; *) shift;; esac
done
x() { local s="${1//%A/$SLURM_ARRAY_JOB_ID}"; s="${s//%a/$SLURM_ARRAY_TASK_ID}"; echo "${s//%t/0}"; }
out=$(x "$out"); err=$(x "$err"); mkdir -p "$(dirname "$out")"
exec "$@" >>"$out" 2>>"$err"
"""
FAKE_SACCT = r"""#!/bin/bash
echo "JobID|State|NodeList"
while [ $# -gt 0 ]; do [ "$1" = -j ] && echo "$2|RUNNING|fake"; shift; done
"""


def test_submitit_slurm_sweep_through_a_fake_sbatch(tmp_path):
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    for name, text in (("sbatch", FAKE_SBATCH), ("srun", FAKE_SRUN), ("sacct", FAKE_SACCT)):
        (bin_ / name).write_text(text)
        (bin_ / name).chmod(0o755)
    cmd = [*SWEEP, "trainer.demo_cap=0", "trainer.total_steps=120", "hydra/launcher=submitit_slurm",
           "hydra.launcher.partition=cpuq", "hydra.launcher.gpus_per_node=1",
           "hydra.launcher.array_parallelism=1", "hydra.launcher.timeout_min=90"]  # fmt: skip
    env = {"PATH": f"{bin_}:{os.environ['PATH']}", "FAKE_SLURM": str(tmp_path)}
    p, out = _run(cmd, tmp_path, env=env)
    assert p.returncode == 0, out
    script = (tmp_path / "job.sh").read_text()
    for line in ("--array=0-1%1", "--partition=cpuq", "--cpus-per-task=2", "--mem=8GB",
                 "--time=90", "--gpus-per-node=1", "--signal=USR2@120", "--job-name=train"):  # fmt: skip
        assert f"#SBATCH {line}\n" in script, script
    assert f"{tmp_path}/sweeps/rpl_single/.submitit/" in script
    jobs = _jobs(tmp_path)
    assert sorted(jobs) == [0, 1] and all((d / "finished").exists() for d in jobs.values())
    assert list((tmp_path / "sweeps").rglob(".submitit/4242_1/4242_1_0_log.out"))


def test_flags_after_the_overrides_keep_working():
    """run_entry adds hydra.job.name=...; it goes after the last override, so that `... -m`
    and `--cfg hydra -p hydra.launcher` at either end still parse."""
    from rmpl.config import with_override

    o = "hydra.job.name=train"
    assert with_override(["experiment=a", "seed=1", "-m"], o) == ["experiment=a", "seed=1", o, "-m"]
    assert with_override(["--cfg", "job", "experiment=a"], o) == ["--cfg", "job", "experiment=a", o]
    assert with_override(["-m"], o) == ["-m", o]
    p, out = _run(
        [sys.executable, "-m", "rmpl.train", "experiment=rpl_single",
         "hydra/launcher=submitit_slurm", "--cfg", "hydra", "-p", "hydra.launcher"],
        ROOT,
    )  # fmt: skip
    assert p.returncode == 0 and "mem_gb: 8" in out and "UserWarning" not in out, out


def test_a_quoted_value_with_commas_is_not_a_sweep():
    """Job folders are named key=value,key=value; `run="sweeps/E/a=1,seed=0"` names one of them."""
    from rmpl.config import expand_ranges

    assert expand_ranges(['run="sweeps/x/env.num_obstacles=2,seed=0"']) == [
        'run="sweeps/x/env.num_obstacles=2,seed=0"'
    ]
    assert expand_ranges(["run='a,b'", "seed=1"]) == ["run='a,b'", "seed=1"]
    assert expand_ranges(["seed=1,2"])[0] == "-m"
    assert expand_ranges(["env.obstacle_speed=[0.02,0.08]"]) == ["env.obstacle_speed=[0.02,0.08]"]
