"""The reach-avoid task (dm_control composer), Section 5.1 of the paper.

Episode
    The arm starts near :data:`rmpl.robot.Q_HOME` (uniform joint noise), a goal is sampled in
    the workspace box, and ``num_obstacles`` *true obstacles* (with ``min_obstacles``, a count
    drawn uniformly per episode from ``min_obstacles..num_obstacles``) are placed on the straight segment
    from the start end-effector position to the goal (at fractions ``t`` of it, with bounded
    lateral noise), not overlapping each other, not containing the goal, and with clearance
    from every robot geom at reset.

Control
    The action is a desired joint acceleration ``qdd`` (rad/s^2), held for one control step
    (``control_dt``). A computed-torque controller tracks it at every physics substep::

        q_ref, qd_ref   integrate qdd from the state at the start of the control step
        tau = M(q) (qdd + Kp (q_ref - q) + Kd (qd_ref - qd)) + c(q, qd) + g(q)

    evaluated with ``mj_rne``. ``qd_ref`` is clipped to the URDF velocity limits and to a braking
    bound ``sqrt(2 a_brake (distance to the limit ahead))`` that brings the reference to rest at
    the joint range, ``q_ref`` to the range, ``tau`` to the URDF effort limits; the joint ranges
    are also MuJoCo joint limits.

Reward (paper Eq. "reward"), each term kept separately::

    r_collide = -10                    on a robot-obstacle contact (episode terminates)
    r_goal    = +5                     while ||x - x_g|| < goal_radius
    r_dist    = -1.6 ||x - x_g|| + 0.75
    r_ctrl    = -0.05 ||a||            added by the RMPflow transform (it sees the residual a)

Outcome: ``success`` = no collision and ``success_hold_s`` (5 s) spent in the goal radius without
interruption; ``near_goal`` = no collision, final distance below ``near_goal_radius``;
``failure`` otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable

from rmpl import robot
from rmpl.env.scene import SHAPES, Arena, GoalMarker, Obstacle, PandaArm

MAX_OBSTACLES = 3
OBSTACLE_FEATURES = 10  # active, pos(3), half extents(3), shape one-hot(3)
MOTIONS = ("none", "linear", "random_walk")


@dataclass(frozen=True)
class TaskConfig:
    """Every setting of the task, validated by :func:`validate`."""

    num_obstacles: int = 1
    min_obstacles: int | None = None  # None: always num_obstacles; else uniform in [min, num]
    obstacle_shapes: tuple[str, ...] = ("cuboid", "sphere")
    image_size: int = 64
    pixels: bool = True
    shadows: bool = False
    goal_radius: float = 0.05
    near_goal_radius: float = 0.07
    success_hold_s: float = 5.0
    end_on_success: bool = True
    horizon: int = 400
    control_dt: float = 0.05
    physics_dt: float = 0.002
    workspace_low: tuple[float, float, float] = (0.30, -0.40, 0.15)
    workspace_high: tuple[float, float, float] = (0.65, 0.40, 0.60)
    start_goal_dist: tuple[float, float] = (0.35, 0.75)
    start_noise: float = 0.15
    lateral_noise: float = 0.03
    obstacle_clearance: float = 0.04
    goal_clearance: float = 0.02
    sphere_radius: tuple[float, float] = (0.035, 0.06)
    cuboid_half: tuple[float, float] = (0.03, 0.05)
    cylinder_radius: tuple[float, float] = (0.03, 0.045)
    cylinder_half_height: tuple[float, float] = (0.05, 0.08)
    obstacle_motion: str = "none"
    obstacle_speed: tuple[float, float] = (0.0, 0.0)
    reward_collide: float = -10.0
    reward_goal: float = 5.0
    dist_slope: float = -1.6
    dist_offset: float = 0.75
    qdd_max: float = 10.0  # rad/s^2: commanded accelerations are clipped to this (tracking holds)
    kp: float = 400.0
    kd: float = 40.0
    extra: dict = field(default_factory=dict)


class ConfigError(ValueError):
    """A bad setting; the message is one line naming the setting and the allowed values."""


def validate(cfg: TaskConfig) -> None:
    if not (0 <= cfg.num_obstacles <= MAX_OBSTACLES):
        raise ConfigError(
            f"env.num_obstacles={cfg.num_obstacles} is outside the allowed range 0..{MAX_OBSTACLES}"
        )
    mn = cfg.min_obstacles
    if mn is not None and not (
        isinstance(mn, int) and not isinstance(mn, bool) and 0 <= mn <= cfg.num_obstacles
    ):
        raise ConfigError(
            f"env.min_obstacles={mn!r} must be null or an integer in 0..env.num_obstacles "
            f"({cfg.num_obstacles})"
        )
    if len(cfg.obstacle_shapes) == 0 and cfg.num_obstacles > 0:
        raise ConfigError(
            f"env.obstacle_shapes is empty; allowed: a non-empty list of {list(SHAPES)}"
        )
    for s in cfg.obstacle_shapes:
        if s not in SHAPES:
            raise ConfigError(
                f"env.obstacle_shapes contains unknown shape {s!r}; allowed: {list(SHAPES)}"
            )
    if not (isinstance(cfg.image_size, int) and cfg.image_size > 0):
        raise ConfigError(
            f"env.image_size={cfg.image_size!r} must be a positive integer (64 or 128 typical)"
        )
    if not cfg.goal_radius > 0:
        raise ConfigError(f"env.goal_radius={cfg.goal_radius} must be > 0 (metres)")
    if cfg.horizon <= 0:
        raise ConfigError(f"env.horizon={cfg.horizon} must be a positive number of steps")
    n_sub = cfg.control_dt / cfg.physics_dt
    if cfg.physics_dt <= 0 or abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
        raise ConfigError(
            f"env.control_dt={cfg.control_dt} must be a positive multiple of env.physics_dt={cfg.physics_dt}"
        )
    lo, hi = np.asarray(cfg.workspace_low), np.asarray(cfg.workspace_high)
    if np.any(lo >= hi):
        raise ConfigError(
            f"env.workspace_low={list(lo)} must be below env.workspace_high={list(hi)} on every axis"
        )
    shoulder = np.array([0.0, 0.0, 0.333])
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    reach = np.linalg.norm(corners - shoulder, axis=1).max()
    if reach > 0.85 or lo[2] < 0.05:
        raise ConfigError(
            f"env.workspace_low/high put goals outside the Panda's reach (corner {reach:.2f} m from the "
            "shoulder; allowed: within 0.85 m of (0, 0, 0.333) and z >= 0.05)"
        )
    if cfg.obstacle_motion not in MOTIONS:
        raise ConfigError(
            f"env.obstacle_motion={cfg.obstacle_motion!r}; allowed: {', '.join(MOTIONS)}"
        )
    sp = cfg.obstacle_speed
    ok = (
        isinstance(sp, list | tuple)
        and len(sp) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in sp)
    )
    if not ok or not (0.0 <= sp[0] <= sp[1]) or not np.all(np.isfinite(sp)):
        raise ConfigError(
            f"env.obstacle_speed={_show(sp)} must be [lo, hi] m/s with 0 <= lo <= hi, e.g. [0.02, 0.08]"
        )
    if cfg.obstacle_motion != "none" and sp[1] <= 0.0:
        raise ConfigError(
            f"env.obstacle_motion={cfg.obstacle_motion} with env.obstacle_speed={_show(sp)} moves "
            "nothing; allowed: a speed range with hi > 0 (m/s), e.g. env.obstacle_speed=[0.02,0.08]"
        )


def _show(v) -> str:
    return str(list(v)) if isinstance(v, list | tuple) else repr(v)


class ReachAvoid(composer.Task):
    """Goal reaching among true obstacles with a Panda, acceleration-commanded."""

    A_BRAKE = 15.0  # rad/s^2: the reference decelerates to rest at a joint limit
    RANDOM_WALK_TURN = 1.0  # 1/sqrt(s): heading noise of obstacle_motion=random_walk

    def __init__(self, cfg: TaskConfig):
        validate(cfg)
        self.cfg = cfg
        self._arena = Arena(shadows=cfg.shadows)
        self.arm = PandaArm()
        self.goal = GoalMarker()
        self._arena.attach(self.arm)
        self._arena.attach(self.goal)
        # One slot per (obstacle index, shape) so any shape can take any slot without recompiling.
        self.slots = {
            (i, s): Obstacle(shape=s, name=f"obst{i}_{s}")
            for i in range(MAX_OBSTACLES)
            for s in SHAPES
        }
        for ob in self.slots.values():
            self._arena.attach(ob)
        self._n_sub = int(round(cfg.control_dt / cfg.physics_dt))
        # Composer steps physics once per control step; the other n_sub - 1 MuJoCo steps run in
        # before_substep on the raw structs (composer's per-substep machinery costs ~50 us each).
        self.set_timesteps(control_timestep=cfg.control_dt, physics_timestep=cfg.control_dt)
        limits = robot.joint_limits()
        self._qd_max = limits.qd_max
        self._tau_max = limits.tau_max
        self._q_min, self._q_max = limits.q_min, limits.q_max
        self._active: list[tuple[Obstacle, np.ndarray, np.ndarray]] = []
        self._obstacle_vel = np.zeros((MAX_OBSTACLES, 3))
        self._n_obstacles = cfg.num_obstacles
        self._renderer = None
        self._ids_ready = False
        self._ref_end = None
        self.goal_pos = np.array([0.5, 0.0, 0.4])
        self.start_pos = self.goal_pos.copy()
        self.collided, self.success = False, False
        self.collision_geom, self.in_goal_steps = -1, 0
        self.terms = {"r_collide": 0.0, "r_goal": 0.0, "r_dist": 0.0}
        self._build_observables()

    # ------------------------------------------------------------------ composer plumbing
    @property
    def root_entity(self):
        return self._arena

    @property
    def task_observables(self):
        return self._task_observables

    def _build_observables(self):

        obs = {
            "q": observable.Generic(lambda p: p.data.qpos[self._qadr].astype(np.float32).copy()),
            "qd": observable.Generic(lambda p: p.data.qvel[self._dadr].astype(np.float32).copy()),
            "ee_pos": observable.Generic(
                lambda p: p.data.site_xpos[self._ee_id].astype(np.float32).copy()
            ),
            "ee_vel": observable.Generic(lambda p: self.ee_velocity(p).astype(np.float32)),
            "goal_pos": observable.Generic(lambda p: self.goal_pos.astype(np.float32).copy()),
            "obstacles": observable.Generic(lambda p: self.obstacle_state().reshape(-1)),
            "obstacles_vel": observable.Generic(lambda p: self.obstacle_velocity().reshape(-1)),
        }
        if self.cfg.pixels:
            obs["pixels"] = observable.Generic(self.render_front)
        for o in obs.values():
            o.enabled = True
            o.update_interval = 1  # composer steps once per control step (see __init__)
        self._task_observables = obs

    def after_compile(self, physics, random_state):
        physics.model.opt.timestep = self.cfg.physics_dt
        self._ids_ready = False
        self._init_ids(physics)

    def _init_ids(self, physics):
        if self._ids_ready:
            return
        bind = physics.bind(self.arm.joints)
        self._qadr = np.asarray(bind.qposadr, dtype=int)
        self._dadr = np.asarray(bind.dofadr, dtype=int)
        self._ee_id = physics.bind(self.arm.ee_site).element_id
        self._robot_geom_ids = np.asarray(physics.bind(self.arm.geoms).element_id, dtype=int)
        self._geom_body = physics.model.geom_bodyid.copy()
        self._obst_geom_ids = {k: physics.bind(o.geom).element_id for k, o in self.slots.items()}
        self._jacp = np.zeros((3, physics.model.nv))
        self._rne = np.zeros(physics.model.nv)
        self._mj_model, self._mj_data = physics.model.ptr, physics.data.ptr
        if not (
            np.array_equal(self._qadr, np.arange(7)) and np.array_equal(self._dadr, np.arange(7))
        ):
            raise RuntimeError("the arm's joints must be the model's first 7 dofs")
        self._sl = slice(0, 7)
        self._two_a = 2.0 * self.A_BRAKE
        self._ids_ready = True

    # ------------------------------------------------------------------ episode sampling
    def initialize_episode(self, physics, random_state):
        self._init_ids(physics)
        cfg = self.cfg
        # a count per episode with env.min_obstacles (drawn only then: fixed-count scene streams
        # stay what they were)
        self._n_obstacles = cfg.num_obstacles
        if cfg.min_obstacles is not None and cfg.min_obstacles < cfg.num_obstacles:
            self._n_obstacles = int(random_state.randint(cfg.min_obstacles, cfg.num_obstacles + 1))
        for _ in range(1000):
            q0 = robot.Q_HOME + random_state.uniform(-cfg.start_noise, cfg.start_noise, 7)
            lim = robot.joint_limits()
            q0 = np.clip(q0, lim.q_min + 0.1, lim.q_max - 0.1)
            physics.data.qpos[self._qadr] = q0
            physics.data.qvel[:] = 0.0
            for ob in self.slots.values():
                ob.park(physics)
            physics.forward()
            start = physics.data.site_xpos[self._ee_id].copy()
            goal = self._sample_goal(start, random_state)
            if goal is None:
                continue
            if self._place_obstacles(physics, start, goal, random_state):
                break
        else:
            raise composer.EpisodeInitializationError(
                "could not sample a valid scene in 1000 tries"
            )
        self.goal_pos = goal
        self.start_pos = start
        physics.bind(self.goal.body).pos = goal
        physics.forward()
        self.collided = False
        self.collision_geom = -1
        self.collision_point = np.zeros(3)
        self.in_goal_steps = 0
        self.max_in_goal_steps = 0
        self.success = False
        self._qdd = np.zeros(7)
        self._ref_end = None
        self.terms = {"r_collide": 0.0, "r_goal": 0.0, "r_dist": 0.0}
        # Obstacle velocities: a uniform direction and a speed from obstacle_speed, per slot. Drawn
        # for every motion (also "none") so the scene stream of static runs stays what it was.
        for i in range(MAX_OBSTACLES):
            v = random_state.normal(size=3)
            self._obstacle_vel[i] = (
                v / np.linalg.norm(v) * random_state.uniform(*cfg.obstacle_speed)
            )

    def _sample_goal(self, start, rs):
        lo, hi = np.asarray(self.cfg.workspace_low), np.asarray(self.cfg.workspace_high)
        for _ in range(100):
            g = rs.uniform(lo, hi)
            d = np.linalg.norm(g - start)
            if self.cfg.start_goal_dist[0] <= d <= self.cfg.start_goal_dist[1]:
                return g
        return None

    def _sample_size(self, shape, rs):
        c = self.cfg
        if shape == "sphere":
            return np.array([rs.uniform(*c.sphere_radius)])
        if shape == "cuboid":
            return rs.uniform(*c.cuboid_half, size=3)
        return np.array([rs.uniform(*c.cylinder_radius), rs.uniform(*c.cylinder_half_height)])

    def _place_obstacles(self, physics, start, goal, rs) -> bool:
        """True obstacles on the start-goal segment; False if this scene cannot host them."""
        cfg = self.cfg
        n = self._n_obstacles
        self._active = []
        if n == 0:
            return True
        seg = goal - start
        length = np.linalg.norm(seg)
        u = seg / length
        # One bin of the segment per obstacle; AABBs must not overlap (gap >= 1 cm).
        edges = np.linspace(0.15, 0.9, n + 1) if n > 1 else np.array([0.3, 0.7])
        for i in range(n):
            ok = False
            for _ in range(40):
                shape = cfg.obstacle_shapes[rs.randint(len(cfg.obstacle_shapes))]
                size = self._sample_size(shape, rs)
                he = Obstacle.half_extents(shape, np.pad(size, (0, 3 - len(size))))
                t = rs.uniform(edges[i], edges[i + 1])
                lat = rs.normal(size=3)
                lat -= lat.dot(u) * u
                lat *= rs.uniform(0, cfg.lateral_noise) / max(np.linalg.norm(lat), 1e-9)
                pos = start + t * seg + lat
                goal_gap = np.linalg.norm(np.maximum(np.abs(goal - pos) - he, 0.0))
                if goal_gap < cfg.goal_radius + cfg.goal_clearance:
                    continue
                if any(np.all(np.abs(pos - p) < he + h + 0.01) for _, p, h in self._active):
                    continue
                if pos[2] - he[2] < 0.0:
                    continue
                ob = self.slots[(i, shape)]
                ob.set_pose(physics, pos, size)
                physics.forward()
                if self.min_robot_distance(physics, ob) < cfg.obstacle_clearance:
                    ob.park(physics)
                    continue
                self._active.append((ob, pos, he))
                ok = True
                break
            if not ok:
                for ob, _, _ in self._active:
                    ob.park(physics)
                self._active = []
                return False
        return True

    # ------------------------------------------------------------------ geometry helpers
    def min_robot_distance(self, physics, ob: Obstacle, distmax: float = 1.0) -> float:
        """Smallest signed distance between the obstacle and any robot geom (metres)."""
        gid = physics.bind(ob.geom).element_id
        m, d = physics.model.ptr, physics.data.ptr
        return min(
            mujoco.mj_geomDistance(m, d, int(r), gid, distmax, None) for r in self._robot_geom_ids
        )

    def clearance(self, physics) -> float:
        """Smallest robot-obstacle distance over the active obstacles (inf with none)."""
        if not self._active:
            return float("inf")
        return min(self.min_robot_distance(physics, ob) for ob, _, _ in self._active)

    def ee_velocity(self, physics) -> np.ndarray:
        mujoco.mj_jacSite(physics.model.ptr, physics.data.ptr, self._jacp, None, self._ee_id)
        return self._jacp[:, self._dadr] @ physics.data.qvel[self._dadr]

    def obstacle_state(self) -> np.ndarray:
        """(3, 10) float32: per slot [active, pos(3), half extents(3), one-hot(cuboid, sphere, cylinder)]."""
        out = np.zeros((MAX_OBSTACLES, OBSTACLE_FEATURES), np.float32)
        for i, (ob, pos, he) in enumerate(self._active):
            out[i, 0] = 1.0
            out[i, 1:4] = pos
            out[i, 4:7] = he
            out[i, 7 + SHAPES.index(ob.shape)] = 1.0
        return out

    def obstacle_velocity(self) -> np.ndarray:
        """(3, 3) float32: per slot the obstacle's velocity (m/s, world frame; the one of its
        last step, which a linear motion keeps), zeros for empty slots and static obstacles."""
        out = np.zeros((MAX_OBSTACLES, 3), np.float32)
        if self.cfg.obstacle_motion != "none":
            out[: len(self._active)] = self._obstacle_vel[: len(self._active)]
        return out

    @property
    def active_obstacles(self):
        return [(ob.shape, pos.copy(), he.copy()) for ob, pos, he in self._active]

    # ------------------------------------------------------------------ rendering
    def render_front(self, physics) -> np.ndarray:
        return self.render(physics, "front", self.cfg.image_size, self.cfg.image_size)

    def render(self, physics, camera: str, height: int, width: int) -> np.ndarray:
        key = (height, width)
        if self._renderer is None:
            self._renderer = {}
        r = self._renderer.get(key)
        if r is None:
            r = mujoco.Renderer(physics.model.ptr, height, width)
            r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.cfg.shadows)
            r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            r.scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0
            self._renderer[key] = r
        cam_id = mujoco.mj_name2id(physics.model.ptr, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        r.update_scene(physics.data.ptr, camera=cam_id)
        return r.render()

    def close_renderers(self):
        for r in (self._renderer or {}).values():
            r.close()
        self._renderer = None

    # ------------------------------------------------------------------ control
    def before_step(self, physics, action, random_state):
        self._qdd = np.clip(
            np.asarray(action, dtype=np.float64).reshape(7), -self.cfg.qdd_max, self.cfg.qdd_max
        )
        self._plan_reference()
        if self.cfg.obstacle_motion != "none":
            self._move_obstacles(physics, random_state)

    def before_substep(self, physics, action, random_state):
        """Run the first n_sub - 1 physics steps here; composer's own step is the last one."""
        m, d = self._mj_model, self._mj_data
        for _ in range(self._n_sub - 1):
            self._control()
            mujoco.mj_step(m, d)
            self._check_contact()
        self._control()

    def _plan_reference(self):
        """Reference (q_ref, qd_ref, qdd_eff) for the n_sub physics steps of this control step.

        Closed form (cumulative sums) under the velocity limit; the sequential recursion with the
        braking bound only when that bound is active somewhere in the step (near a joint limit).
        """
        n, dt, sl = self._n_sub, self.cfg.physics_dt, self._sl
        d = self._mj_data
        q0, qd0 = d.qpos[sl].copy(), d.qvel[sl].copy()
        # Continue from the previous plan's end so that tracking errors do not accumulate, unless
        # the arm is far from it (contact, limits): then re-plan from the measured state.
        end = self._ref_end
        if (
            end is not None
            and np.all(np.abs(end[0] - q0) < 0.05)
            and np.all(np.abs(end[1] - qd0) < 0.3)
        ):
            q0, qd0 = end[0].copy(), end[1].copy()
        k = np.arange(1, n + 1)[:, None]
        qd = np.clip(qd0 + self._qdd * dt * k, -self._qd_max, self._qd_max)
        prev = np.vstack([qd0, qd[:-1]])
        q = q0 + np.cumsum(0.5 * dt * (prev + qd), axis=0)
        room_hi, room_lo = self._q_max - q, q - self._q_min
        ok = (room_hi >= 0).all() and (room_lo >= 0).all()
        ok = (
            ok
            and (qd <= np.sqrt(self._two_a * room_hi)).all()
            and (-qd <= np.sqrt(self._two_a * room_lo)).all()
        )
        if not ok:
            q_ref, qd_ref = q0, qd0
            for i in range(n):
                hi = np.minimum(
                    self._qd_max, np.sqrt(self._two_a * np.maximum(self._q_max - q_ref, 0.0))
                )
                lo = -np.minimum(
                    self._qd_max, np.sqrt(self._two_a * np.maximum(q_ref - self._q_min, 0.0))
                )
                qd_new = np.minimum(np.maximum(qd_ref + self._qdd * dt, lo), hi)
                q_ref = np.clip(q_ref + 0.5 * dt * (qd_ref + qd_new), self._q_min, self._q_max)
                qd_ref = qd_new
                q[i], qd[i] = q_ref, qd_ref
            prev = np.vstack([qd0, qd[:-1]])
        # feed-forward acceleration over step i, and the PD targets at its start (time of control)
        self._ref_qdd = (qd - prev) / dt
        self._ref_q, self._ref_qd = np.vstack([q0, q[:-1]]), prev
        self._ref_end = (q[-1], qd[-1])
        self._ref_i = 0

    def _control(self):
        """Computed torque for the next physics step (module docstring)."""
        m, d, sl, i = self._mj_model, self._mj_data, self._sl, self._ref_i
        self._ref_i = i + 1
        d.qacc[sl] = (
            self._ref_qdd[i]
            + self.cfg.kp * (self._ref_q[i] - d.qpos[sl])
            + self.cfg.kd * (self._ref_qd[i] - d.qvel[sl])
        )
        mujoco.mj_rne(m, d, 1, self._rne)
        d.ctrl[:] = np.minimum(np.maximum(self._rne[sl], -self._tau_max), self._tau_max)

    def after_substep(self, physics, random_state):
        self._check_contact()

    def _check_contact(self):
        d = self._mj_data
        if d.ncon and not self.collided:
            c = d.contact[0]
            g = c.geom1 if c.geom1 in self._robot_geom_ids else c.geom2
            self.collided = True
            self.collision_geom = int(g)
            self.collision_point = np.array(c.pos)

    def _move_obstacles(self, physics, rs):
        """Advance every active obstacle by ``v dt`` (``obstacle_motion`` linear | random_walk).

        The speed ``|v|`` is fixed per episode. ``random_walk`` adds Gaussian noise of std
        ``RANDOM_WALK_TURN * sqrt(dt) * |v|`` per axis to ``v`` and rescales it to ``|v|`` (a random
        walk of the heading: about 0.3 rad per step at dt = 0.05 s). The centre stays in the
        workspace box (``workspace_low/high``, and the obstacle above the floor): a velocity
        component that would leave it is reversed (a bounce), so every step moves by exactly
        ``|v| dt``. The body moves in MuJoCo (the next physics step collides with it, the camera
        sees it) and in the privileged ``obstacles``.
        """
        dt = self.cfg.control_dt
        lo0, hi0 = np.asarray(self.cfg.workspace_low), np.asarray(self.cfg.workspace_high)
        for i, (ob, pos, he) in enumerate(self._active):
            v = self._obstacle_vel[i]
            speed = float(np.linalg.norm(v))
            if speed == 0.0:
                continue
            if self.cfg.obstacle_motion == "random_walk":
                v = v + rs.normal(scale=self.RANDOM_WALK_TURN * np.sqrt(dt) * speed, size=3)
                v *= speed / max(float(np.linalg.norm(v)), 1e-12)
            lo, hi = lo0.copy(), hi0
            lo[2] = max(lo[2], he[2])  # never below the floor
            new = pos + v * dt
            out = ((new < lo) & (v < 0)) | ((new > hi) & (v > 0))
            if out.any():
                v[out] *= -1.0
                new = pos + v * dt
            self._obstacle_vel[i] = v
            pos[:] = new
            physics.bind(ob.body).pos = new

    # ------------------------------------------------------------------ reward / termination
    def get_reward(self, physics):
        cfg = self.cfg
        x = physics.data.site_xpos[self._ee_id]
        dist = float(np.linalg.norm(x - self.goal_pos))
        in_goal = dist < cfg.goal_radius and not self.collided
        self.in_goal_steps = self.in_goal_steps + 1 if in_goal else 0
        self.max_in_goal_steps = max(self.max_in_goal_steps, self.in_goal_steps)
        hold = int(round(cfg.success_hold_s / cfg.control_dt))
        if self.in_goal_steps >= hold:
            self.success = True
        self.dist = dist
        self.terms = {
            "r_collide": cfg.reward_collide if self.collided else 0.0,
            "r_goal": cfg.reward_goal if in_goal else 0.0,
            "r_dist": cfg.dist_slope * dist + cfg.dist_offset,
        }
        return sum(self.terms.values())

    def should_terminate_episode(self, physics):
        return self.collided or (self.cfg.end_on_success and self.success)

    def get_discount(self, physics):
        return 0.0 if self.collided else 1.0

    def collision_link(self, physics) -> str:
        if self.collision_geom < 0:
            return ""
        return physics.model.id2name(int(self._geom_body[self.collision_geom]), "body")
