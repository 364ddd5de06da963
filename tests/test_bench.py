"""``python -m rmpl.bench``: the checkpoint option of the train suite and its bad-input errors."""

import json
import subprocess
import sys

import torch
from smoke import compose_cfg, tiny_run
from tensordict import TensorDict

from rmpl.bench.train import (
    subnormal_fraction,
    time_with_and_without_flush,
    updater_from_checkpoint,
)
from rmpl.memory import make_replay
from rmpl.train import train


def _bench(*args):
    return subprocess.run(
        [sys.executable, "-m", "rmpl.bench", *args], capture_output=True, text=True, timeout=120
    )


def test_updater_from_a_real_checkpoint(tmp_path):
    train(compose_cfg(*tiny_run(120, checkpoint_every=None)), tmp_path)
    up = updater_from_checkpoint(tmp_path / "checkpoint.pt")
    saved = torch.load(tmp_path / "checkpoint.pt", weights_only=False)["updater"]
    for k, v in up.loss.state_dict().items():
        assert torch.equal(v, saved["loss"][k]), k
    assert up.num_updates == saved["num_updates"] > 0
    assert 0.0 <= subnormal_fraction(up) < 1.0
    n_obs = up._actor_layers[0][0].shape[1]
    rb = make_replay(capacity=100, batch_size=16, seed=0)

    rb.extend(
        TensorDict(
            {
                "observation": torch.randn(50, n_obs),
                "action": torch.zeros(50, 7),
                "next": {
                    "observation": torch.randn(50, n_obs),
                    "reward": torch.zeros(50, 1),
                    "done": torch.zeros(50, 1, dtype=torch.bool),
                    "terminated": torch.zeros(50, 1, dtype=torch.bool),
                },
            },
            batch_size=[50],
        )
    )
    (sub_wall, _), (ftz_wall, _) = time_with_and_without_flush(up, rb, blocks=2)
    assert sub_wall > 0 and ftz_wall > 0 and up.flush_denormal


def test_bench_checkpoint_errors(tmp_path):
    r = _bench("rmp", "--checkpoint", str(tmp_path / "x.pt"))
    assert r.returncode == 2 and "train suite only" in r.stderr
    r = _bench("train", "--checkpoint", str(tmp_path / "missing.pt"))
    assert r.returncode == 2 and "no such file" in r.stderr
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    r = _bench("train", "--quick", "--checkpoint", str(junk))
    assert r.returncode == 2 and "not a readable rmpl.train checkpoint" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_update_after_env_step_runs_both():
    from rmpl.bench.train import _filled_replay, make_updater, update_after_env_ms

    up = make_updater(obs_dim=60)
    rb = _filled_replay(500, 60, 7, capacity=1000)
    before = up.num_updates
    ms = update_after_env_ms(up, rb, steps=6)
    assert ms is not None and ms > 0  # the pixel stack exists here (MuJoCo + EGL rendering)
    assert up.num_updates == before + 6


def test_recipe_budget_counts_what_a_real_run_does(tmp_path):
    """The projection's budget (demonstration + DAgger steps, RL steps, evaluations) against the
    files of a real short run of the recipe with the same overrides."""
    from rmpl.bench.train import projected_run_minutes, recipe_budget

    over = ("debug=smoke", "trainer.eval_every=100", "trainer.record_every=0",
            "trainer.record_eval=false", "trainer.progress=false", "env.horizon=30")  # fmt: skip
    b = recipe_budget("rpl_single", ("recipe=teacher", "obs=state", *over))
    # debug=smoke caps: 100 demonstration steps + 2 DAgger rounds of 100; BC 20 per fit
    assert (b["demo_steps"], b["rl_steps"], b["bc_updates"], b["critic_updates"]) == (
        300,
        200,
        60,
        20,
    )
    assert b["labels"] and b["horizon"] == 30
    train(compose_cfg(*over, experiment="rpl_single", recipe="teacher"), tmp_path)
    evals = [json.loads(line) for line in (tmp_path / "evals.jsonl").read_text().splitlines()]
    assert b["eval_episodes"] == 2 * len(evals) == 2 * 3
    assert evals[0]["after"] == "demos+bc_pretrain" and evals[0]["step"] >= b["demo_steps"]
    # linear in the unit costs: each one alone counts its items
    unit = dict(step_ms=0.0, label_ms_=0.0, update_ms=0.0, critic_ms=0.0, bc_ms=0.0)
    minutes = lambda **kw: projected_run_minutes(b, **{**unit, **kw}) * 60_000  # noqa: E731
    assert minutes(label_ms_=1.0) == 500 and minutes(update_ms=1.0) == 200
    assert minutes(step_ms=1.0) == 500 + 6 * 30 and minutes(critic_ms=2.0, bc_ms=1.0) == 100
