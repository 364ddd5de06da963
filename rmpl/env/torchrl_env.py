"""The reach-avoid task as a TorchRL environment.

A thin :class:`torchrl.envs.EnvBase` over a ``dm_control.composer.Environment`` (TorchRL's
``DMControlWrapper`` rejects composer environments and seeds through ``task._random``, which
composer lacks). Keys (all float32 unless noted, batch size ``[]``):

    observation  q (7), qd (7), ee_pos (3), ee_vel (3), goal_pos (3),
                 obstacles (30: 3 slots x [active, pos, half extents, one-hot shape]),
                 obstacles_vel (9: 3 slots x velocity, m/s; zeros unless obstacles move),
                 pixels (H, W, 3) uint8 when ``pixels=True``
    info         ("info", r_collide | r_goal | r_dist | dist | clearance-free flags ...)
    action       desired joint acceleration qdd (7, rad/s^2), clipped to +-``qdd_max`` (10)
    reward       r_collide + r_goal + r_dist  (r_ctrl is added by the RMPflow transform)
    done flags   terminated on collision (discount 0), truncated at the horizon or, with
                 ``end_on_success``, once the success hold time is met (the value bootstraps).
"""

from __future__ import annotations

import numpy as np
import torch
from dm_control import composer
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES, ReachAvoid, TaskConfig

STATE_KEYS = ("q", "qd", "ee_pos", "ee_vel", "goal_pos", "obstacles", "obstacles_vel")
INFO_KEYS = (
    "r_collide",
    "r_goal",
    "r_dist",
    "dist",
    "collided",
    "success",
    "in_goal_steps",
    "collision_body",
)


class ReachAvoidEnv(EnvBase):
    """TorchRL env of :class:`rmpl.env.task.ReachAvoid`."""

    batch_locked = True

    def __init__(self, cfg: TaskConfig, seed: int = 0, device: str | torch.device = "cpu"):
        super().__init__(device=device, batch_size=torch.Size([]))
        self.cfg = cfg
        self.task = ReachAvoid(cfg)
        self._env = composer.Environment(
            self.task,
            random_state=np.random.RandomState(seed),
            recompile_mjcf_every_episode=False,
            strip_singleton_obs_buffer_dim=True,
            raise_exception_on_physics_error=False,
            max_reset_attempts=5,
        )
        self._steps = 0
        self._body_names: list[str] | None = None
        self._make_specs()

    @property
    def physics(self):
        return self._env.physics

    @property
    def composer_env(self) -> composer.Environment:
        return self._env

    def _make_specs(self):
        c = self.cfg
        obs = {
            "q": Unbounded((7,), dtype=torch.float32),
            "qd": Unbounded((7,), dtype=torch.float32),
            "ee_pos": Unbounded((3,), dtype=torch.float32),
            "ee_vel": Unbounded((3,), dtype=torch.float32),
            "goal_pos": Unbounded((3,), dtype=torch.float32),
            "obstacles": Unbounded((MAX_OBSTACLES * OBSTACLE_FEATURES,), dtype=torch.float32),
            "obstacles_vel": Unbounded((MAX_OBSTACLES * 3,), dtype=torch.float32),
        }
        if c.pixels:
            obs["pixels"] = Bounded(0, 255, (c.image_size, c.image_size, 3), dtype=torch.uint8)
        info = Composite(
            r_collide=Unbounded((1,), dtype=torch.float32),
            r_goal=Unbounded((1,), dtype=torch.float32),
            r_dist=Unbounded((1,), dtype=torch.float32),
            dist=Unbounded((1,), dtype=torch.float32),
            collided=Bounded(0, 1, (1,), dtype=torch.bool),
            success=Bounded(0, 1, (1,), dtype=torch.bool),
            in_goal_steps=Unbounded((1,), dtype=torch.int64),
            collision_body=Unbounded((1,), dtype=torch.int64),
        )
        self.observation_spec = Composite(**obs, info=info)
        self.action_spec = Bounded(-c.qdd_max, c.qdd_max, (7,), dtype=torch.float32)
        self.reward_spec = Unbounded((1,), dtype=torch.float32)
        self.done_spec = Composite(
            done=Bounded(0, 1, (1,), dtype=torch.bool),
            terminated=Bounded(0, 1, (1,), dtype=torch.bool),
            truncated=Bounded(0, 1, (1,), dtype=torch.bool),
        )

    # ------------------------------------------------------------------ helpers
    def _obs_td(self, obs: dict) -> dict:
        out = {k: torch.from_numpy(np.asarray(obs[k], dtype=np.float32)) for k in STATE_KEYS}
        if self.cfg.pixels:
            out["pixels"] = torch.from_numpy(np.ascontiguousarray(obs["pixels"]))
        t = self.task
        out["info"] = {
            "r_collide": torch.tensor([t.terms["r_collide"]], dtype=torch.float32),
            "r_goal": torch.tensor([t.terms["r_goal"]], dtype=torch.float32),
            "r_dist": torch.tensor([t.terms["r_dist"]], dtype=torch.float32),
            "dist": torch.tensor(
                [getattr(t, "dist", float(np.linalg.norm(t.start_pos - t.goal_pos)))],
                dtype=torch.float32,
            ),
            "collided": torch.tensor([t.collided]),
            "success": torch.tensor([t.success]),
            "in_goal_steps": torch.tensor([t.in_goal_steps]),
            "collision_body": torch.tensor(
                [int(t._geom_body[t.collision_geom]) if t.collision_geom >= 0 else -1]
            ),
        }
        return out

    def body_name(self, body_id: int) -> str:
        if body_id < 0:
            return ""
        return self.physics.model.id2name(int(body_id), "body")

    # ------------------------------------------------------------------ EnvBase API
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        ts = self._env.reset()
        self._steps = 0
        f = torch.zeros(1, dtype=torch.bool)
        return TensorDict(
            {
                **self._obs_td(ts.observation),
                "done": f,
                "terminated": f.clone(),
                "truncated": f.clone(),
            },
            batch_size=[],
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy().astype(np.float64)
        ts = self._env.step(action)
        self._steps += 1
        last = ts.last() or self._steps >= self.cfg.horizon
        terminated = bool(ts.last() and ts.discount == 0.0)
        truncated = bool(last and not terminated)
        return TensorDict(
            {
                **self._obs_td(ts.observation),
                "reward": torch.tensor([ts.reward], dtype=torch.float32),
                "done": torch.tensor([last]),
                "terminated": torch.tensor([terminated]),
                "truncated": torch.tensor([truncated]),
            },
            batch_size=[],
        )

    def _set_seed(self, seed: int | None):
        self._env.random_state.seed(seed)

    def close(self, *, raise_if_closed: bool = True):
        self.task.close_renderers()
        return super().close(raise_if_closed=raise_if_closed)


def make_env(
    cfg: TaskConfig | None = None, *, seed: int = 0, device: str = "cpu", **overrides
) -> ReachAvoidEnv:
    """Build the base (acceleration-commanded) env; ``overrides`` replace fields of ``cfg``."""
    from dataclasses import replace

    cfg = replace(cfg or TaskConfig(), **overrides)
    if isinstance(cfg.obstacle_shapes, list):
        cfg = replace(cfg, obstacle_shapes=tuple(cfg.obstacle_shapes))
    return ReachAvoidEnv(cfg, seed=seed, device=device)
