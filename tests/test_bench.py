"""``python -m rmpl.bench``: the checkpoint option of the train suite and its bad-input errors."""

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
