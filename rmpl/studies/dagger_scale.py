"""Behaviour cloning + DAgger of the oracle residual, outside the TD3 loop (docs/learning.md).

    python -m rmpl.studies.dagger_scale --hidden 256 --norm --per-round 10000 --rounds 3 \
        --tag h256_norm_b10 rmp.baseline_near_boost=10

Round 0 clones ``--per-round`` steps of noisy (0.2) oracle-residual demonstrations; each later
round lets the cloned actor act (noise 0.1) for ``--per-round`` steps, labels every visited
state with :class:`rmpl.demo.OracleResidual` and refits on all labels. After every round the
deterministic actor runs on the 20 evaluation scenes (seeds 10^6 + i). Writes one JSON line per
round to ``sweeps/study/dagger_scale/TAG.jsonl``. Trailing arguments are Hydra overrides of
``experiment=rpl_single_state``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from torch import nn
from torchrl.envs.utils import step_mdp

from rmpl.demo import OracleResidual
from rmpl.rollout import run_episode, summarize
from rmpl.stack import make_stack, task_config

CONF = str(Path(__file__).resolve().parents[2] / "conf")


class ClonedActor(nn.Module):
    """tanh MLP with an optional input standardisation fitted on the labelled states."""

    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.register_buffer("mu", torch.zeros(dim))
        self.register_buffer("sd", torch.ones(dim))
        self.f = nn.Sequential(
            nn.Linear(dim, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(),
            nn.Linear(hidden, 7), nn.Tanh(),
        )  # fmt: skip

    def forward(self, x):
        return self.f((x - self.mu) / self.sd)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--norm", action="store_true", help="standardise the actor's inputs")
    p.add_argument("--per-round", type=int, default=10000)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--updates", type=int, default=2000, help="BC updates per DAgger round")
    p.add_argument("--updates0", type=int, default=3000, help="BC updates on the demonstrations")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tag", required=True)
    p.add_argument("overrides", nargs="*")
    args = p.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    with initialize_config_dir(config_dir=CONF, version_base=None):
        cfg = compose(
            "config",
            overrides=["experiment=rpl_single_state", f"seed={args.seed}", *args.overrides],
        )
    rmp = OmegaConf.to_container(cfg.rmp)
    task = task_config(OmegaConf.to_container(cfg.env), pixels=False)
    if cfg.obs.kind != "state":
        p.error(f"obs.kind={cfg.obs.kind}: this study runs on the privileged state only")
    kw = dict(
        rmp=rmp,
        obs_kind="state",
        relative=bool(cfg.obs.relative),
        obstacle_padding=cfg.obs.obstacle_padding,
        obstacle_velocity=bool(cfg.obs.obstacle_velocity),
        vae=None,
        device="cpu",
    )
    env = make_stack(task, seed=args.seed, **kw)
    eval_env = make_stack(task, seed=int(cfg.eval.seed), **kw)
    demo = OracleResidual(rmp)
    net = ClonedActor(env.observation_spec["observation"].shape[-1], args.hidden)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    X: list[torch.Tensor] = []
    Y: list[torch.Tensor] = []

    def policy(td):
        td["action"] = net(td["observation"])
        return td

    def rollout(n: int, use_actor: bool, noise: float):
        steps, succ = 0, []
        while steps < n:
            td = env.reset()
            while True:
                with torch.no_grad():
                    label = demo(td.clone())["action"]
                    act = net(td["observation"]) if use_actor else label
                X.append(td["observation"].clone())
                Y.append(label.clone())
                td["action"] = (act + noise * torch.randn_like(act)).clamp(-1, 1)
                td = env.step(td)
                steps += 1
                if bool(td["next", "done"]):
                    succ.append(bool(td["next", "info", "success"]))
                    break
                td = step_mdp(td)
        return steps, succ

    def fit(updates: int):
        x, y = torch.stack(X), torch.stack(Y)
        if args.norm:
            net.mu.copy_(x.mean(0))
            net.sd.copy_(x.std(0).clamp(min=1e-3))
        perm = torch.randperm(len(x))
        test, trn = perm[: len(x) // 10], perm[len(x) // 10 :]
        for _ in range(updates):
            b = trn[torch.randint(len(trn), (256,))]
            loss = ((net(x[b]) - y[b]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            mse = ((net(x[test]) - y[test]) ** 2).mean().item()
        return loss.item(), mse, 1 - mse / y[test].var(0).mean().item()

    out = Path("sweeps/study/dagger_scale")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    steps, succ = rollout(args.per_round, False, 0.2)
    total = steps
    with (out / f"{args.tag}.jsonl").open("w") as log:
        for r in range(args.rounds + 1):
            train_mse, test_mse, r2 = fit(args.updates0 if r == 0 else args.updates)
            with torch.no_grad():
                ev = summarize(
                    [run_episode(eval_env, policy, int(cfg.eval.seed) + i, geometry=False)
                     for i in range(20)]
                )  # fmt: skip
            rec = dict(
                round=r, labelled=len(X), env_steps=total, train_mse=train_mse,
                test_mse=test_mse, r2=r2, success=ev["success_rate"],
                collision=ev["collision_rate"], near=ev["near_goal_rate"],
                rollout_success=float(np.mean(succ)), seconds=time.time() - t0,
            )  # fmt: skip
            print(json.dumps(rec), flush=True)
            log.write(json.dumps(rec) + "\n")
            log.flush()
            if r < args.rounds:
                steps, succ = rollout(args.per_round, True, 0.1)
                total += steps


if __name__ == "__main__":
    main()
