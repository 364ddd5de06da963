"""Policy observations: what the actor and critic see, as TorchRL transforms.

``state`` (privileged, for fast studies)::

    observation = [q, qd, x, xd, goal_pos, obstacles]            (53)
    relative=True adds  goal_pos - x  and per slot  p_i - x       (+3 +9 = 65)
    obstacle_velocity=True adds per slot v_i                       (+9)
    obstacle_features=position zeroes each slot's half extents and shape (a diagnostic: what
    the obstacle's size and shape are worth, which the image latent barely carries)
    obstacle_features=clearance replaces the slots (and their offsets) by the arm's clearance
    per link group, :class:`ClearanceFeatures`: [q, qd, x, xd, goal_pos, clearance, goal_rel]
    (20 + 3 + 4 G + 3), the same vector for any order or repetition of the obstacles

``vision`` (the paper's s_r = [q, qd, x, xd, z])::

    observation = [q, qd, x, xd, z]                                (20 + latent_dim)
    readout adds  goal_hat, obstacles_hat, goal_hat - x, obstacles_hat - x   (+6 +6 n)
    obstacle_features=clearance (with readout) adds  goal_hat, goal_hat - x, clearance to
    spheres at the readout's positions                                       (+6 +4 G)
    actor_latent=False (with readout) drops z: the image reaches the actor only through the
    readout's positions

(the positions a linear readout of z gives, :mod:`rmpl.perception.readout`; not the paper's)

``critic=privileged`` (vision only; an asymmetric critic, Pinto et al. 2018) adds::

    critic_observation = the state observation above with relative=True, same step   (65, ...)

for the critic alone: the simulator knows the obstacles, so the value need not be learnt through
an imprecise latent; the actor, which is what is deployed, still sees only ``observation``
(one seed measured, docs/learning.md "Session 4").

``z`` comes from the frozen beta-VAE encoder transform (:mod:`rmpl.vision.transform`). The
vectors are concatenated by TorchRL's ``CatTensors`` into the key ``"observation"``.

Empty obstacle slots (state only; ``obstacle_padding``): ``zeros`` leaves them as the env writes
them (all features 0, active flag 0); ``repeat`` fills each empty slot with a copy of a present
obstacle (:class:`RepeatObstaclePadding`, key ``"obstacles_padded"``): the same set of obstacles,
so the same world, in the form a policy trained on 3 obstacles has seen (3 active slots). The
env's ``"obstacles"`` (what the teacher and the oracle read) is never changed.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import CatTensors, Transform

from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES
from rmpl.errors import UsageError
from rmpl.perception.slots import padding_sources, repeat_padding

PROPRIO_KEYS = ["q", "qd", "ee_pos", "ee_vel"]


def clearance_groups(points) -> list[np.ndarray]:
    """Control-point indices of :class:`ClearanceFeatures`' link groups: links 3, 4, 5, 6, the
    flange + hand, and the fingers (the spheres beyond the hand, z > 0.17 m in joint 7's frame)."""
    finger = points.offset[:, 2] > 0.17
    links = [np.flatnonzero(points.joint == j) for j in (3, 4, 5, 6)]
    return links + [np.flatnonzero((points.joint == 7) & ~f) for f in (finger, ~finger)]


class RepeatObstaclePadding(Transform):
    """``obstacles_padded`` = :func:`repeat_padding` of ``obstacles`` (module docstring); with
    ``velocities``, ``obstacles_vel_padded`` carries each slot's source obstacle's velocity."""

    def __init__(self, velocities: bool = False):
        self.velocities = velocities
        ins, outs = ["obstacles"], ["obstacles_padded"]
        if velocities:
            ins, outs = ins + ["obstacles_vel"], outs + ["obstacles_vel_padded"]
        super().__init__(in_keys=ins, out_keys=outs)

    def _call(self, td: TensorDictBase) -> TensorDictBase:
        ob = td.get("obstacles")
        src = padding_sources(ob.unflatten(-1, (MAX_OBSTACLES, OBSTACLE_FEATURES))[..., 0] > 0.5)
        td.set("obstacles_padded", repeat_padding(ob, src))
        if self.velocities:
            v = td.get("obstacles_vel").unflatten(-1, (MAX_OBSTACLES, 3))
            v = torch.gather(v, -2, src.unsqueeze(-1).expand_as(v))
            td.set("obstacles_vel_padded", v.flatten(-2))
        return td

    def _reset(self, td, td_reset):
        return self._call(td_reset)

    def transform_observation_spec(self, spec: Composite) -> Composite:
        spec["obstacles_padded"] = Unbounded(
            (MAX_OBSTACLES * OBSTACLE_FEATURES,), dtype=torch.float32, device=spec.device
        )
        if self.velocities:
            spec["obstacles_vel_padded"] = Unbounded(
                (MAX_OBSTACLES * 3,), dtype=torch.float32, device=spec.device
            )
        return spec


class RelativeFeatures(Transform):
    """Adds ``goal_rel = goal_pos - ee_pos`` (3) and ``obstacles_rel`` (3 slots x 3: p_i - x, 0 if
    the slot is empty), from the obstacle slots in ``obstacles_key``."""

    def __init__(self, obstacles_key: str = "obstacles"):
        self.obstacles_key = obstacles_key
        super().__init__(
            in_keys=["ee_pos", "goal_pos", obstacles_key], out_keys=["goal_rel", "obstacles_rel"]
        )

    def _call(self, td: TensorDictBase) -> TensorDictBase:
        x = td.get("ee_pos")
        td.set("goal_rel", td.get("goal_pos") - x)
        ob = td.get(self.obstacles_key).unflatten(-1, (MAX_OBSTACLES, OBSTACLE_FEATURES))
        rel = (ob[..., 1:4] - x.unsqueeze(-2)) * ob[..., :1]
        td.set("obstacles_rel", rel.flatten(-2))
        return td

    def _reset(self, td, td_reset):
        return self._call(td_reset)

    def transform_observation_spec(self, spec: Composite) -> Composite:
        spec["goal_rel"] = Unbounded((3,), dtype=torch.float32, device=spec.device)
        spec["obstacles_rel"] = Unbounded(
            (3 * MAX_OBSTACLES,), dtype=torch.float32, device=spec.device
        )
        return spec


CRITIC_CHOICES = ("same", "privileged")
FEATURE_CHOICES = ("full", "position", "clearance")


class ObstaclePositionsOnly(Transform):
    """``obstacles_pos_only`` = the obstacle slots of ``in_key`` with the half extents and the
    shape one-hot set to 0: [active, p, 0, 0, 0, 0, 0, 0] per slot (``obstacle_features=
    position``). The env's ``obstacles`` (teacher, metrics, a privileged critic) keep them."""

    def __init__(self, in_key: str = "obstacles"):
        super().__init__(in_keys=[in_key], out_keys=["obstacles_pos_only"])

    def _call(self, td: TensorDictBase) -> TensorDictBase:
        ob = td.get(self.in_keys[0]).unflatten(-1, (MAX_OBSTACLES, OBSTACLE_FEATURES)).clone()
        ob[..., 4:] = 0.0
        td.set("obstacles_pos_only", ob.flatten(-2))
        return td

    def _reset(self, td, td_reset):
        return self._call(td_reset)

    def transform_observation_spec(self, spec: Composite) -> Composite:
        spec["obstacles_pos_only"] = Unbounded(
            (MAX_OBSTACLES * OBSTACLE_FEATURES,), dtype=torch.float32, device=spec.device
        )
        return spec


class ClearanceFeatures(Transform):
    """``obstacle_clearance`` (4 G): the arm's clearance to the obstacle set, per link group
    (``obstacle_features=clearance``; not the paper's). With the control-point spheres
    ``(p_k(q), r_k)`` of :data:`rmpl.rmp.collision.CONTROL_POINTS` grouped by
    :func:`clearance_groups`, ``d_o`` the signed surface distance of present obstacle ``o`` and
    ``n_o`` its unit normal (:func:`rmpl.rmp.collision.obstacle_distance`)::

        (k*, o*) = argmin_{k in g, o present} d_o(p_k) - r_k
        c_g      = min(d_o*(p_k*) - r_k*, c_max),     n_g = n_o*(p_k*)   (0 if nothing is present)
        feature_g = [c_g, n_g]                         (4 per group)

    A minimum over the set of obstacles: permuting the slots or repeating an obstacle in
    several of them (``repeat`` padding, a readout's duplicate slots) gives the same vector, so a
    scene with 1 obstacle reads like a 3-obstacle scene whose other two are far away -- the
    input a policy trained on 3 obstacles has seen. Size and shape enter through the distance.
    ``c_max`` (m) caps what is far (also the value with no obstacle)."""

    def __init__(self, in_key: str = "obstacles", c_max: float = 0.5):
        from rmpl.rmp.collision import ControlPoints

        super().__init__(in_keys=["q", in_key], out_keys=["obstacle_clearance"])
        self.c_max = float(c_max)
        self.points = ControlPoints()
        self.groups = clearance_groups(self.points)

    @property
    def width(self) -> int:
        return 4 * len(self.groups)

    def features(self, q: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
        """(7,), (M * F,) -> (4 G,) float64 (class docstring)."""
        from rmpl.rmp.collision import obstacle_distance

        out = np.zeros((len(self.groups), 4))
        out[:, 0] = self.c_max
        ob = obstacles.reshape(-1, OBSTACLE_FEATURES)  # MAX_OBSTACLES rows, or more
        ob = ob[ob[:, 0] > 0.5]
        if len(ob):
            d, n = obstacle_distance(self.points.positions(q), ob)
            d = d - self.points.radius[:, None]
            for i, g in enumerate(self.groups):
                dg = d[g]
                k, o = np.unravel_index(np.argmin(dg), dg.shape)
                if dg[k, o] < self.c_max:
                    out[i] = (dg[k, o], *n[g[k], o])
        return out.reshape(-1)

    def _call(self, td: TensorDictBase) -> TensorDictBase:
        q = td.get("q")
        ob = td.get(self.in_keys[1])
        qn = q.detach().cpu().double().numpy().reshape(-1, q.shape[-1])
        on = ob.detach().cpu().double().numpy().reshape(-1, ob.shape[-1])
        feats = np.stack([self.features(a, b) for a, b in zip(qn, on)])
        feats = torch.as_tensor(feats, dtype=torch.float32, device=q.device)
        td.set("obstacle_clearance", feats.reshape(*q.shape[:-1], self.width))
        return td

    def _reset(self, td, td_reset):
        return self._call(td_reset)

    def transform_observation_spec(self, spec: Composite) -> Composite:
        spec["obstacle_clearance"] = Unbounded(
            (self.width,), dtype=torch.float32, device=spec.device
        )
        return spec


class ObstacleNoise(Transform):
    """``obstacles_noisy`` = ``obstacles`` with each present obstacle's position moved by an
    offset drawn once per episode, ``e_i ~ N(0, sigma^2 I_3)`` (a diagnostic: what a perception
    error of that size costs a state policy; ``eval.obstacle_noise``). Only the policy's input
    moves: the env, the teacher and the metrics keep the true ``obstacles``. A per-episode bias,
    not per-step jitter, because a latent's error is mostly that: the same scene reads the same."""

    def __init__(self, sigma: float, seed: int = 0):
        super().__init__(in_keys=["obstacles"], out_keys=["obstacles_noisy"])
        self.sigma = float(sigma)
        self.gen = torch.Generator().manual_seed(int(seed))
        self.offset = torch.zeros(MAX_OBSTACLES, 3)

    def _call(self, td: TensorDictBase) -> TensorDictBase:
        ob = td.get("obstacles").unflatten(-1, (MAX_OBSTACLES, OBSTACLE_FEATURES)).clone()
        ob[..., 1:4] += self.offset.to(ob) * ob[..., :1]  # empty slots stay zero
        td.set("obstacles_noisy", ob.flatten(-2))
        return td

    def _reset(self, td, td_reset):
        self.offset = torch.randn(MAX_OBSTACLES, 3, generator=self.gen) * self.sigma
        return self._call(td_reset)

    def transform_observation_spec(self, spec: Composite) -> Composite:
        spec["obstacles_noisy"] = Unbounded(
            (MAX_OBSTACLES * OBSTACLE_FEATURES,), dtype=torch.float32, device=spec.device
        )
        return spec


def observation_transforms(
    kind: str,
    relative: bool,
    obstacle_padding: str = "zeros",
    obstacle_velocity: bool = False,
    critic: str = "same",
    out_key: str = "observation",
    obstacle_noise: float = 0.0,
    noise_seed: int = 0,
    readout=None,
    readout_truth: bool = False,
    readout_noise: float = 0.0,
    obstacle_features: str = "full",
    actor_latent: bool = True,
    clearance_radius: float = 0.06,
    readout_hold: bool = False,
    readout_padding: str = "zeros",
    depth_margin: float = 0.0,
    depth_side: str = "both",
) -> list[Transform]:
    """Transforms that build ``out_key`` (after the encoder, for ``vision``).

    ``obstacle_velocity`` (state only): add the obstacles' velocities (9) -- what a policy
    needs to tell a moving obstacle from a still one. ``critic="privileged"`` with ``vision``
    also builds ``"critic_observation"`` (module docstring). ``readout`` (vision): a
    :class:`rmpl.perception.readout.LatentReadout` whose positions and offsets join the observation
    (``readout_truth``: the simulator's positions in their place, moved per episode by
    ``readout_noise`` m per axis; a diagnostic, or the training input of
    ``obs.readout_train=truth``; ``readout_hold`` and ``readout_padding``: the transform's
    ``hold`` and ``padding``, ``eval.readout=first|truth_repeat|truth_ordered``).
    ``obstacle_features="clearance"`` (state, or vision with a readout):
    :class:`ClearanceFeatures` in place of the obstacle slots; with vision it is
    measured to spheres of ``clearance_radius`` m at the readout's positions
    (:class:`rmpl.perception.readout.PerceivedObstacles`, key ``"obstacles_seen"``; ``depth_margin``
    m: each a row of spheres along the camera's ray, a deployment margin; ``depth_side``: the
    row on both sides of the position or only nearer the camera)."""
    if obstacle_padding not in ("zeros", "repeat"):
        raise UsageError(f"obs.obstacle_padding={obstacle_padding!r}; allowed: zeros, repeat")
    if critic not in CRITIC_CHOICES:
        raise UsageError(f"obs.critic={critic!r}; allowed: {', '.join(CRITIC_CHOICES)}")
    if obstacle_noise and (kind != "state" or obstacle_padding != "zeros"):
        raise UsageError(
            f"obstacle noise {obstacle_noise} m (obs. or eval.obstacle_noise) needs obs.kind=state with "
            "obs.obstacle_padding=zeros (it perturbs the privileged obstacle positions)"
        )
    if readout is not None and kind != "vision":
        raise UsageError("obs.readout=true needs obs.kind=vision (it reads the latent z)")
    if obstacle_features not in FEATURE_CHOICES:
        raise UsageError(
            f"obs.obstacle_features={obstacle_features!r}; allowed: {', '.join(FEATURE_CHOICES)}"
        )
    if not actor_latent and (kind != "vision" or readout is None):
        raise UsageError("obs.actor_latent=false needs obs.kind=vision with obs.readout=true")
    if obstacle_features == "position" and kind != "state":
        raise UsageError("obs.obstacle_features=position needs obs.kind=state")
    if obstacle_features == "clearance" and not clearance_radius > 0:
        raise UsageError(f"obs.clearance_radius={clearance_radius} must be > 0 (metres)")
    if obstacle_features == "clearance" and kind == "vision" and readout is None:
        raise UsageError(
            "obs.obstacle_features=clearance with obs.kind=vision needs obs.readout=true "
            "(the clearance is measured to the readout's positions)"
        )
    if obstacle_features == "clearance" and obstacle_velocity:
        raise UsageError("obs.obstacle_features=clearance does not carry obs.obstacle_velocity")
    if kind == "state" and critic == "privileged" and obstacle_features != "full":
        # the actor reads positions only, the critic the whole state (as for images)
        own = observation_transforms(
            kind, relative, obstacle_padding, obstacle_velocity, obstacle_noise=obstacle_noise,
            noise_seed=noise_seed, obstacle_features=obstacle_features,
        )  # fmt: skip
        priv = observation_transforms(
            "state", True, obstacle_padding, obstacle_velocity, out_key="critic_observation"
        )
        return own + priv
    if kind == "vision" and critic == "privileged":
        own = observation_transforms(
            kind, relative, obstacle_padding, obstacle_velocity, readout=readout,
            readout_truth=readout_truth, readout_noise=readout_noise, noise_seed=noise_seed,
            actor_latent=actor_latent, obstacle_features=obstacle_features,
            clearance_radius=clearance_radius, depth_margin=depth_margin, depth_side=depth_side,
        )  # fmt: skip
        # the critic's state carries the relative features whatever ``relative`` says (for vision
        # it has no meaning): they were the better state input (docs/learning.md)
        priv = observation_transforms(
            "state", True, obstacle_padding, obstacle_velocity, out_key="critic_observation"
        )
        return own + priv
    if kind == "state":
        repeat = obstacle_padding == "repeat"
        ob_key = "obstacles_padded" if repeat else "obstacles"
        pre: list[Transform] = []
        if obstacle_noise:
            pre.append(ObstacleNoise(obstacle_noise, noise_seed))
            ob_key = "obstacles_noisy"
        keys = [*PROPRIO_KEYS, "goal_pos", ob_key]
        if repeat:
            pre.append(RepeatObstaclePadding(velocities=obstacle_velocity))
        if obstacle_features == "position":
            pre.append(ObstaclePositionsOnly(ob_key))
            keys[keys.index(ob_key)] = ob_key = "obstacles_pos_only"
        if obstacle_features == "clearance":
            pre.append(ClearanceFeatures(ob_key))
            keys[keys.index(ob_key)] = "obstacle_clearance"
        if relative:
            pre.append(RelativeFeatures(ob_key))
            keys += (
                ["goal_rel"] if obstacle_features == "clearance" else ["goal_rel", "obstacles_rel"]
            )
        if obstacle_velocity:
            keys.append("obstacles_vel_padded" if repeat else "obstacles_vel")
        return [*pre, CatTensors(in_keys=keys, out_key=out_key, del_keys=False)]
    if kind == "vision":
        keys, pre = [*PROPRIO_KEYS, *(["z"] if actor_latent else [])], []
        if readout is not None:
            from rmpl.perception.readout import LatentReadoutTransform

            pre = [
                LatentReadoutTransform(
                    readout,
                    truth=readout_truth,
                    noise=readout_noise,
                    seed=noise_seed,
                    hold=readout_hold,
                    padding=readout_padding,
                )
            ]
            if obstacle_features == "clearance":
                from rmpl.perception.readout import PerceivedObstacles

                seen = "obstacles_seen"
                pre += [
                    PerceivedObstacles(
                        readout.num_slots,
                        clearance_radius,
                        out_key=seen,
                        depth_margin=depth_margin,
                        depth_side=depth_side,
                    ),
                    ClearanceFeatures(seen),
                ]
                keys += ["goal_hat", "goal_hat_rel", "obstacle_clearance"]
            else:
                keys += list(LatentReadoutTransform.OUT)
        return [*pre, CatTensors(in_keys=keys, out_key=out_key, del_keys=False)]
    raise ValueError(f"obs.kind={kind!r}; allowed: state, vision")
