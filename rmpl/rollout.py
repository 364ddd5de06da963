"""One episode with a policy in the full env stack, and the per-episode metrics.

Shared by the training loop's periodic evaluation and by ``rmpl.eval``. Metrics per episode:

    outcome            success | near_goal | failure (docs/env.md)
    collided           robot-obstacle contact (episode terminated with r_collide)
    collision_body     the robot body that touched an obstacle ("" if none)
    final_dist         ||x - x_g|| at the last step (m)
    min_clearance      smallest robot-obstacle distance over the episode (m, MuJoCo geom distance)
    joint_limit_margin smallest distance of any joint to its limit (rad; < 0 if crossed)
    path_length        sum ||x_{t+1} - x_t|| of the end effector (m)
    mean_jerk          mean ||d^3 x / dt^3|| of the end effector (m/s^3), a smoothness measure
    return, r_collide, r_goal, r_dist, r_ctrl, length, action_abs, action_saturated
    readout_goal_error, readout_obstacle_error
                       with a readout policy (``obs.readout=true``): the mean over the episode's
                       steps of ||p_hat - p|| between the position the actor read and the
                       simulator's, for the goal and (averaged over the present slots) the
                       obstacles (m); None without a readout
    readout_goal_error_start, readout_obstacle_error_start
                       the same at the episode's first observation (the arm in its start pose):
                       the scene's readout error, independent of how long the episode ran
    readout_obstacle_miss_start
                       at the first observation, the mean over the present obstacles of the
                       distance to the nearest slot, min_k ||p_i - p_hat_k|| (m): the set error,
                       whichever slot holds which obstacle (obs.deploy.source=padded | set_cnn)
    readout_obstacle_offset_start
                       at the first observation, per present obstacle, the vector from it to
                       its nearest slot, p_hat_k* - p_i in the world frame (m, [[dx, dy, dz],
                       ...]): the direction of that miss
"""

from __future__ import annotations

import math
from collections.abc import Callable
from statistics import NormalDist

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from rmpl import robot

TERMS = ("r_collide", "r_goal", "r_dist", "r_ctrl")
_Z95 = NormalDist().inv_cdf(0.975)  # 1.95996...


def base_env_of(env: EnvBase):
    while hasattr(env, "base_env"):
        env = env.base_env
    return env


class EpisodeStats:
    """Accumulates the metrics of one episode from the tensordicts of its steps."""

    def __init__(self, base, need_geometry: bool):
        self.base = base
        self.need_geometry = need_geometry
        self.sums = dict.fromkeys((*TERMS, "return"), 0.0)
        self.length = 0
        self.abs_a, self.sat = 0.0, 0.0
        self.ee: list[np.ndarray] = []
        self.min_clear = float("inf")
        self.lim = robot.joint_limits()
        self.min_margin = float("inf")
        self.ro_goal, self.ro_obst = [], []

    def start(self, td: TensorDictBase) -> None:
        self.ee.append(td["ee_pos"].cpu().numpy().astype(np.float64))
        self._geometry(td)
        with_ro = "goal_hat" in td.keys()
        self.ro_start = readout_errors(td) if with_ro else (None, None)
        self.ro_miss = readout_miss(td) if with_ro else None
        off = readout_offsets(td) if with_ro else None
        self.ro_offsets = None if off is None else off.tolist()

    def _geometry(self, td):
        q = td["q"].cpu().numpy().astype(np.float64)
        self.min_margin = min(
            self.min_margin, float(np.min(np.minimum(q - self.lim.q_min, self.lim.q_max - q)))
        )
        if self.need_geometry:
            self.min_clear = min(self.min_clear, self.base.task.clearance(self.base.physics))

    def step(self, td: TensorDictBase) -> None:
        nxt = td["next"]
        info = nxt["info"]
        for k in ("r_collide", "r_goal", "r_dist"):
            self.sums[k] += float(info[k])
        self.sums["r_ctrl"] += float(nxt.get("r_ctrl", torch.zeros(1)))
        self.sums["return"] += float(nxt["reward"])
        a = td["action"].abs()
        self.abs_a += float(a.mean())
        self.sat += float((a > 0.99).float().mean())
        self.length += 1
        self.ee.append(nxt["ee_pos"].cpu().numpy().astype(np.float64))
        self._geometry(nxt)
        if "goal_hat" in nxt.keys():
            g, o = readout_errors(nxt)
            self.ro_goal.append(g)
            self.ro_obst += [o] if o is not None else []
        self.last = nxt

    def result(self) -> dict:
        task = self.base.task
        info = self.last["info"]
        collided = bool(info["collided"])
        dist = float(info["dist"])
        success = bool(info["success"]) and not collided
        near = (not success) and (not collided) and dist < task.cfg.near_goal_radius
        ee = np.asarray(self.ee)
        dt = task.cfg.control_dt
        jerk = np.diff(ee, n=3, axis=0) / dt**3 if len(ee) > 3 else np.zeros((1, 3))
        body = int(info["collision_body"])
        return {
            "outcome": "success" if success else ("near_goal" if near else "failure"),
            "collided": collided,
            "collision_body": self.base.body_name(body) if body >= 0 else "",
            "final_dist": dist,
            "min_clearance": self.min_clear if self.need_geometry else None,
            "joint_limit_margin": self.min_margin,
            "path_length": float(np.linalg.norm(np.diff(ee, axis=0), axis=1).sum()),
            "mean_jerk": float(np.linalg.norm(jerk, axis=1).mean()),
            "length": self.length,
            "return": self.sums["return"],
            **{k: self.sums[k] for k in TERMS},
            "action_abs": self.abs_a / max(self.length, 1),
            "action_saturated": self.sat / max(self.length, 1),
            "start_goal_dist": float(np.linalg.norm(task.start_pos - task.goal_pos)),
            "num_obstacles": len(task.active_obstacles),
            "obstacle_offset": _obstacle_offset(task),
            "readout_goal_error": float(np.mean(self.ro_goal)) if self.ro_goal else None,
            "readout_obstacle_error": float(np.mean(self.ro_obst)) if self.ro_obst else None,
            "readout_goal_error_start": self.ro_start[0],
            "readout_obstacle_error_start": self.ro_start[1],
            "readout_obstacle_miss_start": self.ro_miss,
            "readout_obstacle_offset_start": self.ro_offsets,
        }


def readout_errors(td: TensorDictBase) -> tuple[float, float | None]:
    """||goal_hat - goal_pos|| and the mean over present obstacle slots of
    ||obstacles_hat_s - p_s|| (m; None if no slot is present) of one unbatched step."""
    from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES

    goal = float(torch.linalg.vector_norm(td["goal_hat"] - td["goal_pos"]))
    hat = td["obstacles_hat"].reshape(-1, 3)
    ob = td["obstacles"].reshape(MAX_OBSTACLES, OBSTACLE_FEATURES)[: hat.shape[0]]
    present = ob[:, 0] > 0.5
    if not bool(present.any()):
        return goal, None
    err = torch.linalg.vector_norm(hat - ob[:, 1:4], dim=-1)[present]
    return goal, float(err.mean())


def readout_offsets(td: TensorDictBase) -> np.ndarray | None:
    """Per present obstacle i of one unbatched step, ``obstacles_hat_k* - p_i`` with k* =
    argmin_k ||p_i - obstacles_hat_k|| (its nearest slot), shape (present, 3) in m; None if no
    obstacle is present."""
    from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES

    hat = td["obstacles_hat"].reshape(-1, 3).double()
    ob = td["obstacles"].reshape(MAX_OBSTACLES, OBSTACLE_FEATURES)
    present = ob[:, 0] > 0.5
    if not bool(present.any()):
        return None
    p = ob[present, 1:4].double()
    nearest = torch.cdist(p, hat).argmin(1)  # (present,)
    return (hat[nearest] - p).cpu().numpy()


def readout_miss(td: TensorDictBase) -> float | None:
    """The mean over the present obstacles of min_k ||p_i - obstacles_hat_k|| (m; None if no
    obstacle is present) of one unbatched step: the set error of the slots, the mean norm of
    :func:`readout_offsets`."""
    off = readout_offsets(td)
    return None if off is None else float(np.linalg.norm(off, axis=1).mean())


def _obstacle_offset(task) -> float:
    """Smallest distance of an obstacle centre from the start-goal line (m): scene difficulty."""
    obs = task.active_obstacles
    if not obs:
        return float("nan")
    s, g = task.start_pos, task.goal_pos
    u = (g - s) / max(np.linalg.norm(g - s), 1e-9)
    return float(min(np.linalg.norm((p - s) - ((p - s) @ u) * u) for _, p, _ in obs))


def run_episode(
    env: EnvBase,
    policy: Callable[[TensorDictBase], TensorDictBase],
    seed: int,
    *,
    geometry: bool = True,
    on_step: Callable[[TensorDictBase], None] | None = None,
    deterministic: bool = True,
) -> dict:
    """Run one episode on scene ``seed`` (the env is reseeded, so the scene is fixed)."""
    base = base_env_of(env)
    env.set_seed(int(seed))
    td = env.reset()
    stats = EpisodeStats(base, geometry)
    stats.start(td)
    etype = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    with torch.no_grad(), set_exploration_type(etype):
        while True:
            td = policy(td)
            td = env.step(td)
            stats.step(td)
            if on_step is not None:
                on_step(td)
            if bool(td["next", "done"]):
                break
            td = step_mdp(td)
    return stats.result()


def wilson_interval(k: int, n: int, z: float = _Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial rate ``k / n`` (95% at the default ``z``)::

        (p + z^2 / 2n  +-  z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)

    For one checkpoint's success over ``n`` scenes drawn from the scene distribution."""
    if n <= 0:
        return (float("nan"), float("nan"))
    p, zz = k / n, z * z
    centre = (p + zz / (2 * n)) / (1 + zz / n)
    half = z * math.sqrt(p * (1 - p) / n + zz / (4 * n * n)) / (1 + zz / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarize(trials: list[dict]) -> dict:
    n = len(trials)
    count = {k: sum(t["outcome"] == k for t in trials) for k in ("success", "near_goal", "failure")}
    clear = [t["min_clearance"] for t in trials if t.get("min_clearance") is not None]
    clear = [c for c in clear if np.isfinite(c)]
    return {
        "trials": n,
        "success_rate": count["success"] / max(n, 1),
        "success_ci95": list(wilson_interval(count["success"], n)),
        "near_goal_rate": count["near_goal"] / max(n, 1),
        "failure_rate": count["failure"] / max(n, 1),
        "collision_rate": sum(t["collided"] for t in trials) / max(n, 1),
        "mean_final_dist": float(np.mean([t["final_dist"] for t in trials])) if n else float("nan"),
        "mean_path_length": float(np.mean([t["path_length"] for t in trials]))
        if n
        else float("nan"),
        "min_clearance": float(np.min(clear)) if clear else None,
        "mean_min_clearance": float(np.mean(clear)) if clear else None,
        "joint_limit_margin": float(np.min([t["joint_limit_margin"] for t in trials]))
        if n
        else None,
        "mean_jerk": float(np.mean([t["mean_jerk"] for t in trials])) if n else float("nan"),
        "mean_return": float(np.mean([t["return"] for t in trials])) if n else float("nan"),
        **_readout_summary(trials),
    }


def _readout_summary(trials: list[dict]) -> dict:
    """Mean readout errors over all trials and split by success vs not (m): do the failures
    come with the larger errors? Empty without a readout policy."""
    out = {}
    keys = ("readout_goal_error", "readout_obstacle_error")
    for key in (*keys, *(f"{k}_start" for k in keys)):
        errs = [(t[key], t["outcome"] == "success") for t in trials if t.get(key) is not None]
        if not errs:
            continue
        out[f"mean_{key}"] = float(np.mean([e for e, _ in errs]))
        for name, want in (("success", True), ("other", False)):
            part = [e for e, ok in errs if ok == want]
            out[f"mean_{key}_{name}"] = float(np.mean(part)) if part else None
    return out
