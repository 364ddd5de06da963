"""``python -m rmpl.studies.bc_inputs RUN_DIR [RUN_DIR ...] [--updates 6000]``: how well can the
actor's network imitate the teacher from each input, on a run's own replay?

Every transition of the recipe carries the teacher's label ``a*`` (``"demo_action"``,
``trainer.label_online``; :mod:`rmpl.demo`). This study refits, offline, the actor's architecture
(:class:`rmpl.agent.ActorNet`, ``algo.actor_hidden``: 2 x 100 tanh) to those labels by plain
behaviour cloning,

    min_theta  mean_i || pi_theta(s_i) - a*_i ||^2        (Adam 1e-3, batch 256)

from several inputs ``s`` built from the replay's stored observations, and reports the mean
squared error on the training episodes and on held-out ones (the last 20% of the run's episodes,
which the fit never saw), with ``R^2 = 1 - MSE / Var(a*)`` on the held-out ones:

    actor input     the run's own ``"observation"`` (what its actor trained on)
    ... without z   the same with the latent's columns dropped (vision runs)
    exact, no z     [x, xd, g, g - x, p, p - x, q, qd] with the simulator's goal g and obstacle
                    p (the first slot), read from the privileged ``"critic_observation"``
    exact + z       the same plus z (vision runs)

A larger held-out error from one input than from another, on the same transitions and labels,
means that input makes the labels harder to learn from a few hundred episodes: scene-identifying
inputs (the latent; a per-episode offset on the positions) invite the network to fit each
training scene rather than the avoidance. It fits only the transitions that carry a label
(``is_demo``), and needs a run trained with ``obs.critic=privileged`` (the exact state) whose
replay is on disk (a finished run keeps it).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch
import yaml

from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES

PROPRIO = {"ee_pos": 3, "ee_vel": 3, "q": 7, "qd": 7}


def column_slices(dims: dict[str, int]) -> dict[str, slice]:
    """Where each key sits in a ``CatTensors`` concatenation, which orders its keys by name."""
    out, k = {}, 0
    for key in sorted(dims):
        out[key] = slice(k, k + dims[key])
        k += dims[key]
    return out


def critic_layout() -> dict[str, slice]:
    """Columns of the privileged state with relative features (:mod:`rmpl.obs`)."""
    return column_slices(
        {**PROPRIO, "goal_pos": 3, "goal_rel": 3, "obstacles": MAX_OBSTACLES * OBSTACLE_FEATURES,
         "obstacles_rel": 3 * MAX_OBSTACLES}
    )  # fmt: skip


def actor_latent_columns(cfg: dict) -> slice | None:
    """The columns of z in a vision run's ``"observation"`` (None for a state run)."""
    o = cfg["obs"]
    if o["kind"] != "vision" or not o.get("actor_latent", True):
        return None
    dims = {**PROPRIO, "z": int(cfg["vision"]["latent_dim"])}
    if o.get("readout"):
        n = int(cfg["env"]["num_obstacles"])
        dims.update(goal_hat=3, obstacles_hat=3 * n, goal_hat_rel=3, obstacles_hat_rel=3 * n)
    return column_slices(dims)["z"]


def load_replay(run: Path, cfg: dict) -> dict[str, torch.Tensor]:
    """The filled part of the newest ``replay_*`` folder of ``run``, through the buffer the run
    wrote it with (:func:`rmpl.memory.make_replay`, ``loads``)."""
    from rmpl.memory import make_replay

    folders = sorted(run.glob("replay_*"))
    if not folders:
        raise ValueError(f"{run}: no replay_* folder (a finished rmpl.train run keeps its replay)")
    algo = cfg["algo"]
    replay = make_replay(capacity=int(algo["replay_size"]), prioritized=bool(algo["prioritized"]))
    replay.loads(folders[-1])
    data = replay[:]
    if "demo_action" not in data.keys():
        raise ValueError(
            f"{run}: no transition in the replay carries a teacher label (demo_action)"
        )
    if "critic_observation" not in data.keys():
        raise ValueError(
            f"{run}: no critic_observation in the replay (needs obs.critic=privileged)"
        )
    keys = ("observation", "critic_observation", "demo_action", "is_demo", "steps_to_next_obs")
    return {**{k: data[k] for k in keys}, "next/done": data["next", "done"]}


def input_sets(data: dict, z_cols: slice | None) -> dict[str, torch.Tensor]:
    obs, crit, c = data["observation"], data["critic_observation"], critic_layout()
    slot0 = crit[:, c["obstacles"]][:, 1:4]  # the first slot's position
    exact = torch.cat(
        [crit[:, c["ee_pos"]], crit[:, c["ee_vel"]], crit[:, c["goal_pos"]], crit[:, c["goal_rel"]],
         slot0, crit[:, c["obstacles_rel"]][:, :3], crit[:, c["q"]], crit[:, c["qd"]]], 1,
    )  # fmt: skip
    sets = {"actor input": obs}
    if z_cols is not None:
        keep = torch.ones(obs.shape[1], dtype=torch.bool)
        keep[z_cols] = False
        sets["actor input without z"] = obs[:, keep]
    sets["exact, no z"] = exact
    if z_cols is not None:
        sets["exact + z"] = torch.cat([exact, obs[:, z_cols]], 1)
    return sets


def fit_bc(x, y, train, updates: int, hidden=(100, 100), seed: int = 0) -> tuple[float, float]:
    """Train / held-out MSE of the actor's network (:class:`rmpl.agent.ActorNet`, actions in
    [-1, 1]) fitted to (x[train], y[train])."""
    from rmpl.agent import ActorNet

    torch.manual_seed(seed)
    ones = torch.ones(y.shape[1])
    net = ActorNet(x.shape[1], -ones, ones, hidden)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    xtr, ytr, xte, yte = x[train], y[train], x[~train], y[~train]
    gen = torch.Generator().manual_seed(seed)
    for _ in range(updates):
        b = torch.randint(len(xtr), (256,), generator=gen)
        loss = (net(xtr[b]) - ytr[b]).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        return float((net(xtr) - ytr).square().mean()), float((net(xte) - yte).square().mean())


def episode_index(done: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
    """Episode number of each stored transition. With n-step returns the last n transitions of
    an episode all reach its end (``done``); only the last one is a single step from its next
    observation, so an episode ends where ``done`` and ``steps_to_next_obs == 1``."""
    end = done & (steps == 1)
    return torch.cat([torch.zeros(1, dtype=torch.long), end[:-1].long().cumsum(0)])


def study(run: Path, updates: int) -> dict:
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    data = load_replay(run, cfg)
    episode = episode_index(data["next/done"].reshape(-1), data["steps_to_next_obs"].reshape(-1))
    n_ep = int(episode.max()) + 1
    train = episode < int(0.8 * n_ep)
    labelled = data["is_demo"].reshape(-1)  # transitions that carry the teacher's label
    if not bool(labelled.any()):
        raise ValueError(f"{run}: no transition in the replay carries a teacher label (is_demo)")
    y, train = data["demo_action"][labelled], train[labelled]
    var = float(y[~train].var(0).mean())
    rows = {}
    for name, x in input_sets(data, actor_latent_columns(cfg)).items():
        tr, te = fit_bc(x[labelled], y, train, updates, cfg["algo"]["actor_hidden"])
        rows[name] = {"dims": x.shape[1], "train_mse": tr, "held_mse": te, "held_r2": 1 - te / var}
    return {
        "run": str(run),
        "transitions": len(y),
        "episodes": n_ep,
        "label_var": var,
        "fits": rows,
    }


def main(argv=None) -> None:
    p = argparse.ArgumentParser(
        prog="python -m rmpl.studies.bc_inputs", description=__doc__.splitlines()[0]
    )
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--updates", type=int, default=6000)
    p.add_argument("--json", type=Path, default=None, help="also write the results here")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    if a.updates < 1:
        print(f"error: --updates={a.updates}: must be >= 1", file=sys.stderr)
        raise SystemExit(2)
    try:
        results = [study(r, a.updates) for r in a.runs]
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    for res in results:
        print(f"{res['run']}: {res['transitions']} transitions, {res['episodes']} episodes, "
              f"label variance {res['label_var']:.4f}")  # fmt: skip
        print(f"  {'input':24s} {'dims':>4s} {'train MSE':>10s} {'held MSE':>10s} {'held R2':>8s}")
        for name, r in res["fits"].items():
            print(
                f"  {name:24s} {r['dims']:4d} {r['train_mse']:10.4f} {r['held_mse']:10.4f} {r['held_r2']:8.2f}"
            )
    if a.json:
        a.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
