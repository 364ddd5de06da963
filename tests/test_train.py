"""Short real training runs (state observations): outputs, resume, determinism, replay contents."""

import json
import os
import shutil
from pathlib import Path

import pytest
import torch
from smoke import compose_cfg, tiny_run
from tensordict import TensorDict

from rmpl.checkpoint import extend_run, load_checkpoint
from rmpl.config import UsageError, to_container
from rmpl.memory import update_rounds
from rmpl.train import Trainer, train

SMALL = tiny_run(160)


def _cfg(*extra, experiment="rpl_single", **groups):
    return compose_cfg(*SMALL, *extra, experiment=experiment, **groups)


def _episodes(d: Path):
    rows = [json.loads(x) for x in (d / "episodes.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in ("min_clearance",)} for r in rows]


def test_short_run_writes_metrics_checkpoint_and_finished(tmp_path):
    summary = train(_cfg(), tmp_path)
    assert (tmp_path / "finished").exists() and summary["step"] >= 160
    eps = _episodes(tmp_path)
    assert eps and all(r["outcome"] in ("success", "near_goal", "failure") for r in eps)
    for k in (
        "return",
        "r_collide",
        "r_goal",
        "r_dist",
        "r_ctrl",
        "length",
        "action_abs",
        "q_start",
    ):
        assert all(r[k] is not None for r in eps), k
    assert (tmp_path / "evals.jsonl").read_text().strip()  # the final evaluation
    scalars = tmp_path / "logs" / "scalars"
    assert (scalars / "episode" / "return.csv").exists() and (
        scalars / "loss" / "loss_qvalue.csv"
    ).exists()
    s = load_checkpoint(tmp_path / "checkpoint.pt")
    assert s["step"] == summary["step"] and "actor" in s and s["replay_dir"]
    # where the time went (rmpl.timing): the loop's phases, adding up to the total
    timing = json.loads((tmp_path / "finished").read_text())["timing"]
    assert {"env", "act", "store", "update", "eval", "checkpoint"} <= set(timing)
    phases = [v["wall_s"] for k, v in timing.items() if k != "total"]
    assert timing["total"]["wall_s"] == pytest.approx(sum(phases)) and min(phases) >= 0
    assert timing["update"]["wall_s"] > 0 and timing["env"]["ms_per_step"] > 0
    assert (scalars / "perf" / "time_update_s.csv").exists()
    # a finished run is skipped when the same command runs again
    before = (tmp_path / "episodes.jsonl").read_text()
    train(_cfg(), tmp_path)
    assert (tmp_path / "episodes.jsonl").read_text() == before


def test_two_seeded_runs_are_identical(tmp_path):
    train(_cfg(), tmp_path / "a")
    train(_cfg(), tmp_path / "b")
    assert _episodes(tmp_path / "a") == _episodes(tmp_path / "b")
    pa = load_checkpoint(tmp_path / "a" / "checkpoint.pt")["actor"]
    pb = load_checkpoint(tmp_path / "b" / "checkpoint.pt")["actor"]
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    train(_cfg("seed=1"), tmp_path / "c")
    assert _episodes(tmp_path / "c") != _episodes(tmp_path / "a")


def test_resume_after_kill_equals_uninterrupted_run(tmp_path, monkeypatch):
    train(_cfg(), tmp_path / "straight")
    monkeypatch.setenv("RMPL_KILL_AFTER_CHECKPOINT_EPISODE", "2")
    with pytest.raises(SystemExit, match="killed"):
        train(_cfg(), tmp_path / "killed")
    assert not (tmp_path / "killed" / "finished").exists()
    k = load_checkpoint(tmp_path / "killed" / "checkpoint.pt")
    assert 0 < k["step"] < 160
    monkeypatch.delenv("RMPL_KILL_AFTER_CHECKPOINT_EPISODE")
    # what a kill between two checkpoints leaves behind: records past the checkpoint
    ret = Path("logs/scalars/episode/return.csv")
    with (tmp_path / "killed" / ret).open("a") as f:
        f.write(f"{k['step'] + 7},-1.0\n")
    train(_cfg(), tmp_path / "killed")  # the same command again: resumes
    assert _episodes(tmp_path / "killed") == _episodes(tmp_path / "straight")
    assert (tmp_path / "killed" / ret).read_text() == (tmp_path / "straight" / ret).read_text()
    a = load_checkpoint(tmp_path / "straight" / "checkpoint.pt")
    b = load_checkpoint(tmp_path / "killed" / "checkpoint.pt")
    assert a["step"] == b["step"] and all(
        torch.equal(a["actor"][x], b["actor"][x]) for x in a["actor"]
    )
    # the phase times are checkpointed: the resumed run reports the time before the kill too
    before = k["timing"]["update"]["wall_s"]
    after = json.loads((tmp_path / "killed" / "finished").read_text())["timing"]
    assert after["update"]["wall_s"] > before > 0


def test_extend_a_finished_run_past_its_end(tmp_path):
    """trainer.extend_from: the short run's checkpoint, replay and history continue to the new
    budget; the short run is left as it was; wrong settings stop before anything is copied."""
    short, long = tmp_path / "short", tmp_path / "long"
    train(_cfg(), short)
    files = {p.name: p.read_bytes() for p in short.iterdir() if p.is_file()}
    for bad, msg in (
        (("trainer.total_steps=100",), "not below trainer.total_steps=100"),
        (("trainer.total_steps=300", "algo.lr=0.002"), "that run has algo.lr=0.001"),
        (("trainer.total_steps=300", "seed=1"), "that run has seed=0"),
    ):
        with pytest.raises(UsageError, match=msg):
            train(_cfg(*bad, f"trainer.extend_from={short}"), long)
        assert not (long / "checkpoint.pt").exists()
    with pytest.raises(UsageError, match="no checkpoint.pt there"):
        train(_cfg("trainer.total_steps=300", f"trainer.extend_from={tmp_path}"), long)
    summary = train(_cfg("trainer.total_steps=300", f"trainer.extend_from={short}"), long)
    assert summary["step"] >= 300 and (long / "finished").exists()
    assert {p.name: p.read_bytes() for p in short.iterdir() if p.is_file()} == files
    ext = json.loads((long / "extended_from.json").read_text())
    s = load_checkpoint(short / "checkpoint.pt")
    assert ext == {"run": str(short), "step": s["step"], "episode": s["episode"]}
    # the history continues: the short run's episodes, then more
    eps_short, eps_long = _episodes(short), _episodes(long)
    assert eps_long[: len(eps_short)] == eps_short and len(eps_long) > len(eps_short)
    assert eps_long[-1]["step"] >= 300
    # ... and training is the same as one run of the longer budget (evaluations do not touch
    # the training RNG); the extended run has one more evaluation, where the short one ended
    train(_cfg("trainer.total_steps=300"), tmp_path / "straight")
    assert eps_long == _episodes(tmp_path / "straight")
    steps = lambda d: [json.loads(x)["step"] for x in (d / "evals.jsonl").read_text().splitlines()]  # noqa: E731
    assert steps(long) == [s["step"], *steps(tmp_path / "straight")]
    # the phase times accumulate over both parts
    t_short = json.loads((short / "finished").read_text())["timing"]["update"]["wall_s"]
    assert summary["timing"]["update"]["wall_s"] > t_short
    # the same command again: finished, nothing to do
    before = (long / "episodes.jsonl").read_text()
    train(_cfg("trainer.total_steps=300", f"trainer.extend_from={short}"), long)
    assert (long / "episodes.jsonl").read_text() == before
    # the evaluation interval may change on the way (it does not change the training)
    often = ("trainer.total_steps=300", "trainer.eval_every=40", f"trainer.extend_from={short}")
    train(_cfg(*often), tmp_path / "often")
    assert _episodes(tmp_path / "often") == eps_long
    assert len(steps(tmp_path / "often")) > len(steps(long))
    # ... and so may the thread counts (how fast, not what, it computes)
    cfg = _cfg("trainer.total_steps=300", "threads=2", "vision.num_threads=1")
    assert extend_run(short, tmp_path / "threads", to_container(cfg)) == s["step"]


def test_replay_stores_residuals_and_priorities_change(tmp_path):
    cfg = _cfg()
    tr = Trainer(cfg, tmp_path)
    td = tr.env.reset()
    for _ in range(80):
        td["action"] = tr.env.action_spec.rand()
        td = tr.env.step(td)
        tr._store(td, None)
        td = td["next"] if not bool(td["next", "done"]) else tr.env.reset()
    data = tr.replay[:]
    assert data["action"].abs().max() <= 1.0  # residuals in [-1, 1], not joint accelerations
    assert (
        "pixels" not in data.keys(True)
        and data["observation"].shape[-1] == tr.env.observation_spec["observation"].shape[-1]
    )
    sampler = tr.replay._sampler
    p0 = torch.tensor([sampler._sum_tree[i] for i in range(len(tr.replay))])
    for _ in range(5):
        tr.updater.train_step(tr.replay)
    p1 = torch.tensor([sampler._sum_tree[i] for i in range(len(tr.replay))])
    assert not torch.allclose(p0, p1)


def test_updater_settings_come_from_the_config(tmp_path):
    tr = Trainer(_cfg("algo.matmul_precision=bf16"), tmp_path)
    assert tr.updater.matmul_precision == "bf16" and tr.updater.flush_denormal
    assert Trainer(_cfg(), tmp_path / "b").updater.matmul_precision == "ieee"


def test_algo_update_selects_the_td3_implementation(tmp_path):
    """algo.update_path: the hand-written update (rmpl.td3_fast, the default) or TorchRL's TD3Loss."""
    from rmpl.loss import TD3Updater
    from rmpl.td3_fast import FastTD3Updater

    assert isinstance(Trainer(_cfg(), tmp_path / "a").updater, FastTD3Updater)
    tr = Trainer(_cfg("algo.update_path=torchrl"), tmp_path / "b")
    assert type(tr.updater) is TD3Updater and tr.updater.path == "torchrl"
    with pytest.raises(UsageError, match="algo.update_path='adam'; allowed: fast, torchrl"):
        train(_cfg("algo.update_path=adam"), tmp_path / "c")
    with pytest.raises(UsageError, match="update_path=torchrl cannot train obs.critic=privileged"):
        train(_cfg("algo.update_path=torchrl", "obs.critic=privileged"), tmp_path / "d")


def test_saving_best_keeps_the_last_checkpoints_replay(tmp_path):
    """best.pt is written without a replay; it must not delete the replay folder that
    checkpoint.pt points at (a kill before the next checkpoint would leave no resumable run)."""
    from rmpl.checkpoint import save_checkpoint
    from rmpl.memory import make_replay

    replay = make_replay(capacity=100, prioritized=True, alpha=0.6, beta=0.4, batch_size=4)
    replay.extend(TensorDict({"x": torch.arange(10.0)}, batch_size=[10]))
    save_checkpoint(tmp_path, {"episode": 3}, replay)
    save_checkpoint(tmp_path, {"episode": 4}, None, name="best.pt")
    rdir = tmp_path / load_checkpoint(tmp_path / "checkpoint.pt")["replay_dir"]
    assert rdir.is_dir()
    back = make_replay(capacity=100, prioritized=True, alpha=0.6, beta=0.4, batch_size=4)
    back.loads(rdir)
    assert torch.equal(back[:]["x"], torch.arange(10.0))
    save_checkpoint(tmp_path, {"episode": 5}, replay)  # the next checkpoint replaces it
    assert [d.name for d in tmp_path.glob("replay_*")] == ["replay_0000005"]


def test_a_checkpoint_without_its_replay_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("RMPL_KILL_AFTER_CHECKPOINT_EPISODE", "2")
    with pytest.raises(SystemExit, match="killed"):
        train(_cfg(), tmp_path)
    monkeypatch.delenv("RMPL_KILL_AFTER_CHECKPOINT_EPISODE")
    before = (tmp_path / "checkpoint.pt").read_bytes()
    for d in tmp_path.glob("replay_*"):
        shutil.rmtree(d)
    with pytest.raises(UsageError, match="replay folder .* is missing"):
        train(_cfg(), tmp_path)
    assert (tmp_path / "checkpoint.pt").read_bytes() == before


def test_corrupt_checkpoint_is_refused_and_kept(tmp_path):
    (tmp_path / "checkpoint.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(UsageError, match="corrupt"):
        train(_cfg(), tmp_path)
    assert (tmp_path / "checkpoint.pt").read_bytes() == b"not a checkpoint"
    assert os.listdir(tmp_path) == ["checkpoint.pt"]


def test_replay_priority_statistics_are_logged(tmp_path):
    train(_cfg("algo.prioritized=true"), tmp_path)
    pm = (
        (tmp_path / "logs" / "scalars" / "replay" / "priority_mean.csv")
        .read_text()
        .strip()
        .splitlines()
    )
    vals = [float(x.split(",")[1]) for x in pm]
    assert vals and all(v > 0 for v in vals) and len(set(vals)) > 1


def test_recording_does_not_change_training(tmp_path):
    train(_cfg(), tmp_path / "plain")
    train(_cfg("trainer.record_every=1", "trainer.record_eval=true"), tmp_path / "rec")
    assert list((tmp_path / "rec" / "recordings").glob("*.rrd"))
    assert _episodes(tmp_path / "plain") == _episodes(tmp_path / "rec")


def test_dagger_and_critic_warmup_count_their_env_steps(tmp_path):
    """Demonstrations, DAgger rounds and critic warm-up run, and their env steps enter the budget."""
    cfg = _cfg(
        "trainer.demo_steps=60",
        "trainer.bc_pretrain_updates=5",
        "trainer.dagger_rounds=1",
        "trainer.dagger_steps=40",
        "trainer.critic_warmup_updates=4",
        "trainer.bc_batch_size=32",
        "trainer.total_steps=200",
        experiment="rpl_single",
        recipe="teacher",
    )
    summary = train(cfg, tmp_path)
    evals = [json.loads(x) for x in (tmp_path / "evals.jsonl").read_text().splitlines()]
    first = evals[0]
    assert first["after"] == "demos+bc_pretrain"
    assert first["step"] >= 100  # 60 demo + 40 DAgger steps at least (whole episodes)
    s = load_checkpoint(tmp_path / "checkpoint.pt")
    assert s["updater"]["num_updates"] >= 4  # the critic warm-up went through the updater
    rl_steps = sum(e["length"] for e in _episodes(tmp_path))
    assert summary["step"] == first["step"] + rl_steps
    with pytest.raises(UsageError, match="trainer.dagger_steps"):
        train(_cfg("trainer.dagger_steps=-3"), tmp_path / "bad")


def test_online_labels_mark_every_rl_transition_as_a_demonstration(tmp_path):
    cfg = _cfg(
        "trainer.label_online=true",
        "trainer.demo_steps=0",
        "trainer.warmup_steps=0",
        "trainer.total_steps=50",
        experiment="rpl_single",
        recipe="teacher",
    )
    train(cfg, tmp_path)
    from rmpl.memory import make_replay

    replay = make_replay(capacity=5000, prioritized=True, alpha=0.6, beta=0.4, batch_size=8)
    replay.loads(tmp_path / load_checkpoint(tmp_path / "checkpoint.pt")["replay_dir"])
    data = replay[:]
    assert len(data) >= 40 and bool(data["is_demo"].all())
    # the labels are the oracle's residual, not the executed (noisy) action
    assert not torch.allclose(data["demo_action"], data["action"])
    assert data["demo_action"].abs().max() <= 1.0


def test_a_budget_spent_on_demonstrations_still_leaves_a_checkpoint(tmp_path):
    cfg = _cfg(
        "trainer.demo_steps=80", "trainer.total_steps=20", experiment="rpl_single", recipe="teacher"
    )
    summary = train(cfg, tmp_path)
    s = load_checkpoint(tmp_path / "checkpoint.pt")
    assert s["step"] == summary["step"] >= 80 and s["replay_dir"]


def test_update_rounds_give_the_update_to_data_ratio():
    for every in (1, 2, 3):
        for n in (1, 4):
            steps = range(n, 120 + 1, n)  # the step counter after each (batched) env step
            total = sum(update_rounds(s, n, every) for s in steps)
            assert total == 120 // every, (every, n)
    assert [update_rounds(s, 1, 2) for s in range(1, 7)] == [0, 1, 0, 1, 0, 1]


def test_update_every_halves_the_updates_of_a_real_run(tmp_path):
    counts = []
    for every in (1, 2):
        train(_cfg(f"algo.update_every={every}"), tmp_path / str(every))
        counts.append(
            load_checkpoint(tmp_path / str(every) / "checkpoint.pt")["updater"]["num_updates"]
        )
    assert counts[0] > 0 and abs(counts[1] - counts[0] / 2) <= 1, counts


def test_pretraining_on_a_cache_miss_leaves_the_run_as_a_cache_hit_would(tmp_path, monkeypatch):
    """The first run of a vision experiment pretrains its VAE and fits its readout in-process;
    that must not move the run's RNG streams, or the first run of a command would differ from
    every rerun of it, which finds the cache (session 14: it did)."""
    import random

    import numpy as np

    monkeypatch.chdir(tmp_path)  # the VAE cache (outputs/vae) starts empty here
    cfg = compose_cfg(
        "debug=smoke", "vision.num_threads=1",
        "trainer.progress=false", "trainer.record_eval=false",
        experiment="rpl_single", recipe="teacher", obs="vision",  # perception=readout (A's)
    )  # fmt: skip
    seen = []
    for name in ("miss", "hit"):
        (tmp_path / name).mkdir()
        tr = Trainer(cfg, tmp_path / name)
        actor = {k: v.clone() for k, v in tr.actor.state_dict().items()}
        seen.append(
            (tr.vae_info["source"], actor, torch.rand(8), np.random.rand(8), random.random())
        )
    (src_a, actor_a, *draws_a), (src_b, actor_b, *draws_b) = seen
    assert (src_a, src_b) == ("pretrained", "cache")
    assert (tmp_path / "miss" / "vae.json").read_text().count("readout")  # the readout was fitted
    assert actor_a.keys() == actor_b.keys() and all(
        torch.equal(actor_a[k], actor_b[k]) for k in actor_a
    )
    assert torch.equal(draws_a[0], draws_b[0])
    assert np.array_equal(draws_a[1], draws_b[1]) and draws_a[2] == draws_b[2]


def test_periodic_evaluations_do_not_change_the_run(tmp_path):
    """Evaluations run on their own env and scenes: the training episodes and the actor are the
    same with an evaluation every 50 steps as with none before the end."""
    often = [o for o in SMALL if not o.startswith("trainer.eval_every=")] + [
        "trainer.eval_every=50"
    ]
    train(compose_cfg(*often, experiment="rpl_single"), tmp_path / "often")
    train(_cfg(), tmp_path / "once")
    evals = (tmp_path / "often" / "evals.jsonl").read_text().splitlines()
    assert len(evals) >= 3  # the test has teeth only if evaluations ran mid-run
    assert _episodes(tmp_path / "often") == _episodes(tmp_path / "once")
    pa = load_checkpoint(tmp_path / "often" / "checkpoint.pt")["actor"]
    pb = load_checkpoint(tmp_path / "once" / "checkpoint.pt")["actor"]
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def _logged(run: Path, name: str) -> list[tuple[float, float]]:
    rows = (run / "logs" / "scalars" / name).read_text().strip().splitlines()
    return [(float(a), float(b)) for a, b in (r.split(",")[:2] for r in rows)]


@pytest.mark.parametrize("num_envs", [1, 2])
def test_per_beta_stays_fixed_by_default_and_anneals_when_asked(tmp_path, num_envs):
    envs = f"collector.num_envs={num_envs}"
    # the batched loop (rmpl/parallel.py) only for the schedule: its workers are slow to start
    if num_envs == 1:
        train(_cfg(envs), tmp_path / "fixed")
        fixed = _logged(tmp_path / "fixed", "replay/beta.csv")
        assert fixed and all(b == pytest.approx(0.4) for _, b in fixed)
    train(_cfg(envs, "algo.beta_end=1.0", "algo.beta_anneal_steps=200"), tmp_path / "anneal")
    rl_start = load_checkpoint(tmp_path / "anneal" / "checkpoint.pt")["rl_start"]
    rows = _logged(tmp_path / "anneal", "replay/beta.csv")
    for step, b in rows:  # set every env step, logged after episodes: on the line
        want = 0.4 + 0.6 * min(max(step - rl_start, 0) / 200, 1.0)
        assert b == pytest.approx(want, abs=1e-6), (step, b)
    assert rows[-1][1] > rows[0][1] and max(b for _, b in rows) <= 1.0


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("algo.beta_end=1.5", "algo.beta_end=1.5 must be a number in"),
        ("algo.beta_anneal_steps=0", "algo.beta_anneal_steps=0 must be a positive integer"),
        ("algo.prioritized=false", "needs algo.prioritized=true"),
    ],
)
def test_bad_per_beta_schedules_are_refused(tmp_path, override, match):
    extra = ("algo.beta_end=1.0", override) if "beta_end" not in override else (override,)
    with pytest.raises(UsageError, match=match):
        train(_cfg(*extra), tmp_path)
    assert not (tmp_path / "checkpoint.pt").exists()
