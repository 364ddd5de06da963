"""Several envs per run (``collector.num_envs > 1``, rmpl/parallel.py): short real runs of the one
RL loop (``rmpl.train.run_rl``) on a batch of N envs; N = 1 is tests/test_train.py's."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from smoke import compose_cfg, tiny_run
from torchrl.envs.utils import step_mdp

from rmpl.checkpoint import load_checkpoint
from rmpl.config import UsageError, to_container
from rmpl.train import train

ROOT = Path(__file__).resolve().parent.parent
SMALL = tiny_run(161)  # odd: the last batched step of 2 envs overshoots by one


def _cfg(*extra, experiment="rpl_single", **groups):
    return compose_cfg(*SMALL, *extra, experiment=experiment, **groups)


def _episodes(d: Path) -> list[dict]:
    return [json.loads(x) for x in (d / "episodes.jsonl").read_text().splitlines()]


def _replay(d: Path):
    from rmpl.memory import make_replay

    replay = make_replay(capacity=5000, prioritized=True, alpha=0.6, beta=0.4, batch_size=8)
    replay.loads(d / load_checkpoint(d / "checkpoint.pt")["replay_dir"])
    return replay[:]


def _check_records(eps: list[dict], horizon: int) -> None:
    assert [e["episode"] for e in eps] == list(range(len(eps)))
    assert all(a["step"] <= b["step"] for a, b in zip(eps, eps[1:]))
    for e in eps:
        assert e["outcome"] in ("success", "near_goal", "failure")
        assert 1 <= e["length"] <= horizon and e["q_start"] is not None
        assert np.isfinite([e["return"], e["final_dist"], e["start_goal_dist"]]).all()
        assert e["num_obstacles"] == 1 and e["collided"] == (e["r_collide"] < 0)
        assert (e["collision_body"] != "") == e["collided"]


def test_two_parallel_envs_through_the_cli(tmp_path):
    """``python -m rmpl.train ... collector.num_envs=2``: ParallelEnv workers, all outputs."""
    run = tmp_path / "run"
    p = subprocess.run(
        [sys.executable, "-m", "rmpl.train", "experiment=rpl_single", "recipe=paper", "obs=state",
         *SMALL,
         "collector.num_envs=2", f"hydra.run.dir={run}"],
        cwd=ROOT, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert (run / "finished").exists() and (run / "best.pt").exists()
    summary = json.loads((run / "finished").read_text())
    s = load_checkpoint(run / "checkpoint.pt")
    assert s["step"] == summary["step"] and 161 <= s["step"] < 161 + 2  # within one batched step
    eps = _episodes(run)
    assert len(eps) == summary["episode"] >= 3
    _check_records(eps, horizon=40)
    assert sum(e["length"] for e in eps) <= s["step"]
    # n_step = 1: every env step of both envs is one transition in the replay
    data = _replay(run)
    assert len(data) == s["step"] and data["action"].abs().max() <= 1.0
    # the first batched step wrote env 0 then env 1: their reset observations, seeds 1000, 1001
    from rmpl.parallel import env_seeds
    from rmpl.settings import task_config
    from rmpl.stack import make_stack

    cfg = _cfg()
    task = task_config(to_container(cfg.env), pixels=False)
    assert env_seeds(0, 2) == [1000, 1001]
    for i, seed in enumerate(env_seeds(0, 2)):
        env = make_stack(task, rmp=to_container(cfg.rmp), seed=seed)
        assert torch.allclose(data["observation"][i], env.reset()["observation"])
    assert not torch.allclose(data["observation"][0], data["observation"][1])
    assert (run / "evals.jsonl").read_text().strip()


def test_bad_num_envs_is_one_line_and_exit_2(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "rmpl.train", "experiment=rpl_single", "obs=state",
         "collector.num_envs=0",
         f"hydra.run.dir={tmp_path}/run"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2, p.stdout + p.stderr
    err = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "collector.num_envs" in err[0], p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    for bad in ("1.5", "two", "-2", "true"):
        with pytest.raises(UsageError, match="collector.num_envs"):
            train(_cfg(f"collector.num_envs={bad}"), tmp_path / "x")
    with pytest.raises(UsageError, match="collector.backend"):
        train(_cfg("collector.num_envs=2", "collector.backend=threads"), tmp_path / "y")


def test_resume_after_kill_finishes_the_budget(tmp_path, monkeypatch):
    """Serial backend (same loop, no worker processes): killed after a checkpoint, resumed."""
    cfg = _cfg("collector.num_envs=3", "collector.backend=serial")
    monkeypatch.setenv("RMPL_KILL_AFTER_CHECKPOINT_EPISODE", "2")
    with pytest.raises(SystemExit, match="killed"):
        train(cfg, tmp_path)
    k = load_checkpoint(tmp_path / "checkpoint.pt")
    assert 0 < k["step"] < 161 and k["step"] % 3 == 0 and k["episode"] >= 2
    before = _episodes(tmp_path)
    assert len(before) == k["episode"]
    monkeypatch.delenv("RMPL_KILL_AFTER_CHECKPOINT_EPISODE")
    summary = train(cfg, tmp_path)
    assert (tmp_path / "finished").exists() and 161 <= summary["step"] < 164
    eps = _episodes(tmp_path)
    assert eps[: len(before)] == before and len(eps) > len(before)
    _check_records(eps, horizon=40)
    assert len(_replay(tmp_path)) == summary["step"]  # n_step = 1, nothing lost or duplicated


def test_online_labels_and_q_ramp_in_the_batched_loop(tmp_path):
    from torchrl.record.loggers import get_logger
    from tqdm import tqdm

    from rmpl.books import Books
    from rmpl.train import Trainer, run_rl

    cfg = _cfg(
        "trainer.label_online=true",
        "trainer.demo_steps=0",
        "trainer.warmup_steps=0",
        "trainer.total_steps=40",
        "algo.q_weight_ramp=1000",
        "algo.batch_size=16",  # updates start at step 16 (+ n-step delay)
        "collector.num_envs=2",
        "collector.backend=serial",
        experiment="rpl_single",
        recipe="teacher",
    )
    tr = Trainer(cfg, tmp_path)
    logger = get_logger("csv", logger_name=str(tmp_path), experiment_name="logs")
    T = cfg.trainer
    books = Books(tr, logger, tqdm(disable=True), total_steps=T.total_steps,
                  eval_every=T.eval_every, checkpoint_every=T.checkpoint_every)  # fmt: skip
    run_rl(tr, books)
    books.close()
    assert tr.step == 40 and tr.updater.q_weight == pytest.approx(40 / 1000)
    assert books.updates > 0 and books.updates % 2 == 0  # 2 envs x algo.utd per batched step
    data = tr.replay[:]
    assert len(data) >= 30 and bool(data["is_demo"].all())  # n_step = 3: in-flight windows left
    assert not torch.allclose(data["demo_action"], data["action"])
    assert set(data.keys(True, True)) >= {"observation", "steps_to_next_obs", "demo_action"}


def test_episode_records_from_tensordicts_equal_the_base_envs(tmp_path):
    """EnvView (what a worker's episode record is computed from) vs the base env itself."""
    from rmpl.parallel import EnvView, episode_result, new_stats
    from rmpl.rollout import EpisodeStats, base_env_of
    from rmpl.settings import task_config
    from rmpl.stack import make_stack

    cfg = _cfg(experiment="rpl_multi", recipe="teacher")
    task = task_config(to_container(cfg.env), pixels=False)
    env = make_stack(task, rmp=to_container(cfg.rmp), seed=3)
    base = base_env_of(env)
    torch.manual_seed(0)
    for _ in range(3):
        td = env.reset()
        ref = EpisodeStats(base, need_geometry=False)
        ref.start(td)
        view = EnvView(task, base.body_name)
        got = new_stats(view, td)
        while True:
            td["action"] = env.action_spec.rand()
            td = env.step(td)
            ref.step(td)
            got.step(td)
            if bool(td["next", "done"]):
                break
            td = td["next"]
        a, b = ref.result(), episode_result(view, got)
        assert a.keys() == b.keys()
        for k in a:
            if isinstance(a[k], float) and not np.isnan(a[k]):
                assert b[k] == pytest.approx(a[k], rel=1e-5, abs=1e-6), k
            elif not (isinstance(a[k], float) and np.isnan(b[k])):
                assert a[k] == b[k], k


def _vision_cfg(tmp_path, num_envs: int, *extra):
    """A 40-step rpl_single run (the paper's recipe: the actor reads z) on a saved random VAE
    (latent 16)."""
    from rmpl.vision.vae import BetaVAE, save_vae

    torch.manual_seed(0)
    path = save_vae(tmp_path / "vae.pt", BetaVAE(64, 16).eval(), {})
    return _cfg(
        "trainer.total_steps=40",
        "trainer.warmup_steps=20",
        "trainer.demo_steps=0",
        "env.horizon=16",
        f"collector.num_envs={num_envs}",
        f"obs.vae_checkpoint={path}",
        *extra,
        experiment="rpl_single",
        obs="vision",
    )


def test_vision_with_two_workers(tmp_path):
    """obs=vision: each ParallelEnv worker gets the loaded (frozen) VAE and encodes its pixels."""
    summary = train(_vision_cfg(tmp_path, 2), tmp_path / "run")
    assert summary["step"] == 40 and summary["episode"] >= 2
    data = _replay(tmp_path / "run")
    assert "pixels" not in data.keys(True) and data["observation"].shape[-1] == 7 + 7 + 3 + 3 + 16
    z = data["observation"][:, -16:]
    assert z.abs().max() <= 1.0 and not torch.allclose(z[0], z[1])


@pytest.mark.parametrize("num_envs", [1, 2])
def test_vision_with_an_asymmetric_critic(tmp_path, num_envs):
    """obs.critic=privileged: the replay holds the privileged state beside the latent observation,
    for both steps of every transition; the critic reads it and the actor does not."""
    summary = train(_vision_cfg(tmp_path, num_envs, "obs.critic=privileged"), tmp_path / "run")
    assert summary["step"] >= 40  # one env ends at an episode boundary
    data = _replay(tmp_path / "run")
    n_obs, n_priv = 7 + 7 + 3 + 3 + 16, 53 + 12
    assert data["observation"].shape[-1] == n_obs
    assert data["critic_observation"].shape[-1] == n_priv
    assert data["next", "critic_observation"].shape[-1] == n_priv
    # the privileged state is the true one: its goal entries are the env's goal (columns 20-22)
    assert not torch.equal(data["critic_observation"], data["next", "critic_observation"])
    s = load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    crit = s["updater"]["loss"]
    w0 = [v for k, v in crit.items() if k.startswith("qvalue_network_params") and "0.weight" in k]
    assert w0 and w0[0].shape[-1] == n_priv + 7
    actor_w0 = [v for k, v in s["actor"].items() if k.endswith("weight")][0]
    assert actor_w0.shape[-1] == n_obs


def test_one_env_is_the_trainers_own_env_as_a_batch_of_one(tmp_path):
    """N = 1: the loop's batch is the trainer's env itself (rmpl.parallel.LocalEnv), [1]-shaped,
    stepping exactly as the env does; it resets only when asked, after the bookkeeping."""
    from rmpl.parallel import LocalEnv
    from rmpl.stack import make_stack
    from rmpl.train import Trainer

    tr = Trainer(_cfg(), tmp_path)
    twin = make_stack(tr.task, seed=tr.run.seed, **tr.stack_kw)  # the same env, alone
    envs = LocalEnv(tr.env)
    td, ref = envs.reset(), twin.reset()
    assert td.batch_size == (1,) and envs.action_spec.shape == (1, 7)
    torch.manual_seed(0)
    for _ in range(3):
        td["action"] = envs.action_spec.rand()
        ref["action"] = td["action"][0]
        td, ref = envs.step(td), twin.step(ref)
        assert td.batch_size == (1,)
        for key in ("observation", ("next", "observation"), ("next", "reward")):
            assert torch.equal(td[0][key], ref[key]), key
        td, ref = step_mdp(td), step_mdp(ref)
    assert envs.reset_done(td, [False]) is td  # not done: the episode goes on
    fresh = envs.reset_done(td, [True])
    assert torch.equal(fresh[0]["observation"], twin.reset()["observation"])
    envs.close()  # leaves the trainer's env open: evaluations and demonstrations use it
    assert tr.env.reset().batch_size == ()
