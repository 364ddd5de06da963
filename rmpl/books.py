"""The books of a training run: what follows each episode end of the loop (:mod:`rmpl.train`).

One record per episode in ``episodes.jsonl`` and its scalars in the logger; the phase clock,
losses, exploration and replay statistics; a periodic evaluation on validation scenes into
``evals.jsonl`` (``best.pt`` when it is the best so far); a checkpoint every
``trainer.checkpoint_every`` episodes and at the budget (:mod:`rmpl.checkpoint`).
"""

from __future__ import annotations

import json
import os
import time
from collections import deque

import numpy as np

from rmpl.checkpoint import save_checkpoint


def replay_stats(replay) -> dict[str, float]:
    """Size, and for PER beta and the mean / max stored priority p_i = (|delta_i| + eps)^alpha."""
    from rmpl.memory import get_beta

    out = {"size": float(len(replay))}
    beta = get_beta(replay)
    if beta is not None:
        out["beta"] = beta
    sampler = getattr(replay, "_sampler", None)
    tree = getattr(sampler, "_sum_tree", None)
    n = len(replay)
    if tree is not None and n:
        total = float(tree.query(0, n))
        out["priority_mean"] = total / n
        mp = getattr(sampler, "_max_priority", None)
        if mp is not None and mp[0] is not None:
            out["priority_max"] = float(mp[0])
    return out


def _log_episode(logger, rec: dict, step: int) -> None:
    for k in (
        "return",
        "r_collide",
        "r_goal",
        "r_dist",
        "r_ctrl",
        "length",
        "final_dist",
        "action_abs",
        "action_saturated",
    ):
        logger.log_scalar(f"episode/{k}", float(rec[k]), step=step)
    for k in ("success", "near_goal", "failure"):
        logger.log_scalar(f"episode/{k}", float(rec["outcome"] == k), step=step)


class Books:
    """What follows episode ends in :func:`rmpl.train.run_rl`: records, logs, evaluations,
    checkpoints, for a :class:`rmpl.train.Trainer` ``tr``.

    ``episode(result)`` writes one episode's record; ``after_episodes(first)`` then logs, and
    evaluates / checkpoints when due; ``first`` is the episode count before the episodes just
    recorded (a batched step of several envs may end several at once).
    """

    def __init__(
        self, tr, logger, bar, *, total_steps: int, eval_every: int, checkpoint_every: int
    ):
        self.tr, self.logger, self.bar = tr, logger, bar
        self.total, self.eval_every = total_steps, eval_every
        self.checkpoint_every = checkpoint_every
        self.recent: deque[float] = deque(maxlen=20)
        self.t0, self.s0, self.updates, self.losses = time.time(), tr.step, 0, None
        self.ep_file = (tr.run_dir / "episodes.jsonl").open("a")
        self.ev_file = (tr.run_dir / "evals.jsonl").open("a")
        self.saved_at = -1

    def episode(self, result: dict) -> None:
        tr = self.tr
        tr.episode += 1
        self.recent.append(float(result["outcome"] == "success"))
        self.ep_file.write(json.dumps(result) + "\n")
        self.ep_file.flush()
        _log_episode(self.logger, result, tr.step)

    def after_episodes(self, first: int) -> None:
        tr, logger, run_dir = self.tr, self.logger, self.tr.run_dir
        total = self.total
        if tr.step > self.s0:
            el = time.time() - self.t0
            logger.log_scalar("perf/env_steps_per_s", (tr.step - self.s0) / el, step=tr.step)
            logger.log_scalar("perf/updates_per_s", self.updates / el, step=tr.step)
            for phase, sec in tr.clock.wall.items():
                logger.log_scalar(f"perf/time_{phase}_s", sec, step=tr.step)
        if self.updates:
            for k, v in self.losses.items():
                logger.log_scalar(f"loss/{k}", float(v), step=tr.step)
        logger.log_scalar("explore/sigma", float(tr.explore.sigma), step=tr.step)
        for k, v in replay_stats(tr.replay).items():
            logger.log_scalar(f"replay/{k}", v, step=tr.step)
        self.bar.set_postfix(
            ep=tr.episode,
            succ=f"{np.mean(self.recent):.0%}",
            best=f"{max(tr.best_success, 0):.0%}",
        )
        if tr.step >= tr.next_eval or tr.step >= total:
            tr.clock.lap("books")
            ev = tr.evaluate()
            tr.next_eval += self.eval_every
            self.ev_file.write(json.dumps(ev) + "\n")
            self.ev_file.flush()
            for k in (
                "success_rate",
                "near_goal_rate",
                "failure_rate",
                "collision_rate",
                "mean_final_dist",
            ):
                logger.log_scalar(f"eval/{k}", float(ev[k]), step=tr.step)
            self.bar.write(
                f"[eval @ {tr.step}] success {ev['success_rate']:.0%} near {ev['near_goal_rate']:.0%} "
                f"collide {ev['collision_rate']:.0%}"
            )
            if ev["success_rate"] > tr.best_success:
                tr.best_success = ev["success_rate"]
                save_checkpoint(run_dir, tr.state(), None, name="best.pt")
            tr.clock.lap("eval")
        # every trainer.checkpoint_every episodes (the count may pass a multiple with N > 1 envs)
        ce = self.checkpoint_every
        if tr.episode // ce > first // ce or tr.step >= total:
            tr.clock.lap("books")
            save_checkpoint(run_dir, tr.state(), tr.replay)
            self.saved_at = tr.step
            tr.clock.lap("checkpoint")
            stop = os.environ.get("RMPL_KILL_AFTER_CHECKPOINT_EPISODE")  # tests: simulate a kill
            if stop is not None and tr.episode >= int(stop) and tr.step < total:
                raise SystemExit(
                    f"[rmpl.train] killed after the checkpoint at episode {tr.episode}"
                )

    def close(self) -> None:
        if self.saved_at != self.tr.step:  # the budget ran out before the loop (demonstrations)
            self.tr.clock.lap("books")
            save_checkpoint(self.tr.run_dir, self.tr.state(), self.tr.replay)
            self.tr.clock.lap("checkpoint")
        self.bar.close()
        self.ep_file.close()
        self.ev_file.close()
