"""Brownian-motion image collection through the real env and RMPflow stack (paper Sec. 4.1).

The residual ``a`` follows an Ornstein-Uhlenbeck process (Uhlenbeck & Ornstein 1930)::

    a_{t+1} = a_t - theta a_t + sigma N(0, I),     clipped to [-1, 1]

fed to the same RMPflow transform as training (with the baseline on, so the arm sweeps between
start and goal and past the obstacles). Episodes are short (``episode_length``) so that obstacle
shapes and poses vary widely; each scene has 1-3 obstacles of every configured shape.

Stored (TensorDict memmap, one row per image; rows are written one episode slice at a time)::

    pixels (N, H, W, 3) uint8     goal_pos (N, 3)        q (N, 7)
    obstacles_pos (N, 3, 3)       obstacles_size (N, 3, 3)   obstacles_shape (N, 3) int (-1: none)
    obstacle_mask (N, 3) bool     num_obstacles (N,) int
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
from tensordict import TensorDict
from tqdm import tqdm

from rmpl.env import MAX_OBSTACLES, OBSTACLE_FEATURES, TaskConfig


def collect_brownian(
    task: TaskConfig,
    *,
    rmp,
    size: int,
    episode_length: int,
    seed: int,
    theta: float = 0.15,
    sigma: float = 0.6,
    progress: bool = True,
    counts: tuple[int, ...] | list[int] | None = None,
) -> TensorDict:
    """Collect ``size`` images with labels; obstacle counts cycle through ``counts`` (default
    1..3). With ``episode_length=1`` each image is a new scene, the arm at its start pose.
    ``rmp``: the tree (:class:`rmpl.settings.RmpSettings` or a dict), always with the baseline."""
    from rmpl.settings import ObsSettings, RmpSettings
    from rmpl.stack import make_stack

    rmp = replace(RmpSettings.of(rmp), baseline=True)
    obs = ObsSettings(kind="state")
    counts = list(range(1, MAX_OBSTACLES + 1)) if counts is None else [int(c) for c in counts]
    if not counts or any(not 1 <= c <= MAX_OBSTACLES for c in counts):
        raise ValueError(f"obstacle counts {counts}: each in 1..{MAX_OBSTACLES}")
    envs = {}
    for n in counts:
        t = replace(
            task,
            num_obstacles=n,
            min_obstacles=None,
            pixels=True,
            horizon=episode_length,
            end_on_success=False,
        )
        envs[n] = make_stack(t, rmp=rmp, obs=obs, seed=seed * 10 + n)
    H = task.image_size
    cols = {
        "pixels": torch.zeros(size, H, H, 3, dtype=torch.uint8),
        "goal_pos": torch.zeros(size, 3),
        "q": torch.zeros(size, 7),
        "obstacles_pos": torch.zeros(size, MAX_OBSTACLES, 3),
        "obstacles_size": torch.zeros(size, MAX_OBSTACLES, 3),
        "obstacles_shape": torch.full((size, MAX_OBSTACLES), -1, dtype=torch.int64),
        "obstacle_mask": torch.zeros(size, MAX_OBSTACLES, dtype=torch.bool),
        "num_obstacles": torch.zeros(size, dtype=torch.int64),
    }
    rng = np.random.default_rng(seed)
    i, ep = 0, 0
    bar = tqdm(total=size, disable=not progress, desc="collect", dynamic_ncols=True)
    while i < size:
        env = envs[counts[ep % len(counts)]]
        ep += 1
        td = env.reset()
        a = rng.uniform(-1, 1, 7)
        rows: dict[str, list[torch.Tensor]] = {"pixels": [], "goal_pos": [], "q": [], "obs": []}
        steps = min(episode_length, size - i)
        for t in range(steps):
            for k in ("pixels", "goal_pos", "q"):
                rows[k].append(td[k])
            rows["obs"].append(td["obstacles"])
            a = np.clip(a - theta * a + sigma * rng.normal(size=7), -1.0, 1.0)
            if t == steps - 1:  # the last image is in: no step to render a frame nobody keeps
                break
            td["action"] = torch.as_tensor(a, dtype=torch.float32)
            td = env.step(td)
            if bool(td["next", "done"]):
                break
            td = td["next"]
        # one slice write per episode (a row at a time through TensorDict costs ~0.2 ms a row)
        n = len(rows["q"])
        sl = slice(i, i + n)
        for k in ("pixels", "goal_pos", "q"):
            cols[k][sl] = torch.stack(rows[k])
        ob = torch.stack(rows["obs"]).view(n, MAX_OBSTACLES, OBSTACLE_FEATURES)
        present = ob[..., 0] > 0.5
        cols["obstacles_pos"][sl] = ob[..., 1:4]
        cols["obstacles_size"][sl] = ob[..., 4:7]
        cols["obstacles_shape"][sl] = torch.where(present, ob[..., 7:].argmax(-1), -1)
        cols["obstacle_mask"][sl] = present
        cols["num_obstacles"][sl] = present.sum(-1)
        i += n
        bar.update(n)
    out = TensorDict(cols, batch_size=[size])
    bar.close()
    for e in envs.values():
        e.close()
    return out
