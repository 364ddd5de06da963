"""``python -m rmpl.bench viz``: what Rerun recording costs.

Per-step cost of the env stack with and without an :class:`rmpl.viz.EpisodeRecorder`, and the
training-throughput overhead at the default interval (one recorded episode every
``trainer.record_every`` = 200 episodes plus the first scene of each evaluation), taking the env
step alone as the training step: an upper bound, since a real training step also runs a TD3 update.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import torch

from rmpl.bench import Metric


def _episode(env, steps: int, rec=None) -> float:
    td = env.reset()
    if rec is not None:
        rec.start(td)
    t = time.perf_counter()
    for _ in range(steps):
        td["action"] = torch.zeros(7)
        td = env.step(td)
        if rec is not None:
            rec.step(td)
        td = td["next"] if not bool(td["next", "done"]) else env.reset()
    return (time.perf_counter() - t) / steps


def run(quick: bool = False) -> dict[str, Metric]:
    from rmpl.env import TaskConfig
    from rmpl.stack import make_stack
    from rmpl.viz import EpisodeRecorder

    steps = 100 if quick else 400
    task = TaskConfig(num_obstacles=0, horizon=10_000, image_size=64, pixels=True)
    env = make_stack(task, rmp={"baseline": True}, seed=0)
    _episode(env, 20)
    base = _episode(env, steps)
    with tempfile.TemporaryDirectory() as d:
        rec = EpisodeRecorder(Path(d) / "ep.rrd", env)
        with_rec = _episode(env, steps, rec)
        rec.finish({"outcome": "failure"})
    env.close()
    per_step = with_rec - base
    interval = 200
    overhead = per_step / interval / base
    return {
        "step_ms": Metric(base * 1e3, None, "ms", "max"),
        "recorded_step_ms": Metric(with_rec * 1e3, None, "ms", "max"),
        "recording_ms_per_step": Metric(per_step * 1e3, None, "ms", "max"),
        "recording_overhead_default_interval": Metric(overhead, 0.10, "fraction", "max"),
    }
