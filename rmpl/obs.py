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

``critic=privileged`` (an asymmetric critic, Pinto et al. 2018; with state, when
``obstacle_features`` hides part of the state from the actor) adds::

    critic_observation = the state observation above with relative=True, same step   (65, ...)

for the critic alone: the simulator knows the obstacles, so the value need not be learnt through
an imprecise latent; the actor, which is what is deployed, still sees only ``observation``.

What is built is decided by :class:`rmpl.settings.ObsSettings` (the run's ``obs.*``) and a
:class:`rmpl.settings.Reading` (how this env reads the positions: training, the periodic
evaluation, deployed, or a privileged diagnostic).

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
from rmpl.settings import ObsSettings, Reading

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


def observation_transforms(
    obs: ObsSettings,
    reading: Reading | None = None,
    *,
    readout=None,
    seed: int = 0,
    out_key: str = "observation",
) -> list[Transform]:
    """Transforms that build ``out_key`` (after the encoder, for ``vision``) for ``obs``.

    ``readout`` (vision, exactly when ``obs.readout``): a
    :class:`rmpl.perception.readout.LatentReadout` (or what reads positions in its place,
    :class:`rmpl.perception.set_cnn.SetPerception`) whose positions and offsets join the
    observation, read as ``reading`` says (default: the readout of every image) (:class:`rmpl.perception.readout.LatentReadoutTransform`;
    ``seed``: its per-episode noise). ``obs.obstacle_features="clearance"``:
    :class:`ClearanceFeatures` in place of the obstacle slots; with vision measured to spheres of
    ``obs.clearance_radius`` m at the readout's positions
    (:class:`rmpl.perception.readout.PerceivedObstacles`, key ``"obstacles_seen"``, each a row
    along the camera's ray with ``reading.depth_margin``). ``obs.critic="privileged"`` also builds
    ``"critic_observation"`` (module docstring)."""
    reading = Reading() if reading is None else reading
    vision = obs.kind == "vision"
    if readout is not None and not vision:
        raise UsageError("obs.readout=true needs obs.kind=vision (it reads the latent z)")
    if (readout is not None) != obs.readout:
        raise ValueError(
            f"obs.readout={obs.readout} but a readout was {'' if readout is not None else 'not '}"
            "given (rmpl.perception.readout.resolve_readout)"
        )
    if readout is None and reading != Reading():
        raise ValueError(f"{reading} needs a readout (obs.readout=true)")
    if vision:
        own = _vision_transforms(obs, reading, readout, seed, out_key)
    else:
        own = _state_transforms(obs, out_key)
    if obs.critic == "privileged" and (vision or obs.obstacle_features != "full"):
        # the actor reads part of the state (or the image), the critic the whole state
        own += observation_transforms(obs.critic_state(), out_key="critic_observation")
    return own


def _state_transforms(obs: ObsSettings, out_key: str) -> list[Transform]:
    repeat = obs.obstacle_padding == "repeat"
    ob_key = "obstacles_padded" if repeat else "obstacles"
    pre: list[Transform] = []
    keys = [*PROPRIO_KEYS, "goal_pos", ob_key]
    if repeat:
        pre.append(RepeatObstaclePadding(velocities=obs.obstacle_velocity))
    if obs.obstacle_features == "position":
        pre.append(ObstaclePositionsOnly(ob_key))
        keys[keys.index(ob_key)] = ob_key = "obstacles_pos_only"
    clearance = obs.obstacle_features == "clearance"
    if clearance:
        pre.append(ClearanceFeatures(ob_key))
        keys[keys.index(ob_key)] = "obstacle_clearance"
    if obs.relative:
        pre.append(RelativeFeatures(ob_key))
        keys += ["goal_rel"] if clearance else ["goal_rel", "obstacles_rel"]
    if obs.obstacle_velocity:
        keys.append("obstacles_vel_padded" if repeat else "obstacles_vel")
    return [*pre, CatTensors(in_keys=keys, out_key=out_key, del_keys=False)]


def _vision_transforms(obs: ObsSettings, reading: Reading, readout, seed: int, out_key: str):
    keys, pre = [*PROPRIO_KEYS, *(["z"] if obs.actor_latent else [])], []
    if readout is not None:
        from rmpl.perception.readout import LatentReadoutTransform, PerceivedObstacles

        pre = [
            LatentReadoutTransform(
                readout, truth=reading.truth, noise=reading.noise, seed=seed, hold=reading.hold
            )
        ]
        if obs.obstacle_features == "clearance":
            seen = "obstacles_seen"
            pre += [
                PerceivedObstacles(
                    readout.num_slots,
                    obs.clearance_radius,
                    out_key=seen,
                    depth_margin=reading.depth_margin,
                ),
                ClearanceFeatures(seen),
            ]
            keys += ["goal_hat", "goal_hat_rel", "obstacle_clearance"]
        else:
            keys += list(LatentReadoutTransform.OUT)
    return [*pre, CatTensors(in_keys=keys, out_key=out_key, del_keys=False)]
