"""Builders of the full env stack, one way through (docs/architecture.md)::

    ReachAvoidEnv (qdd in)  ->  RMPflowTransform (residual a in, qdd out, + r_ctrl)
                            ->  [VAEEncoderTransform: pixels -> z]  ->  [LatentReadoutTransform]
                            ->  [RelativeFeatures]
                            ->  CatTensors -> "observation"

Every builder takes typed settings (:mod:`rmpl.settings`) or explicit arguments; only the
entry points read the Hydra config.
"""

from __future__ import annotations

from dataclasses import asdict

import torch
from torchrl.envs import Compose, TransformedEnv

from rmpl.env import TaskConfig, make_env
from rmpl.obs import observation_transforms
from rmpl.settings import ObsSettings, Reading, RmpSettings

# the default observation of make_stack: the relative privileged state
STATE = ObsSettings(kind="state", relative=True)


def make_rmpflow(rmp: RmpSettings | dict | None = None, **overrides):
    """The RMP tree of ``rmp`` (:class:`rmpl.settings.RmpSettings`, or a dict of its keys; its
    defaults are the only ones), with ``overrides`` on top; ``collision=True`` adds the analytic
    collision-avoidance leaf (:mod:`rmpl.rmp.collision`: scale, influence radius, repulsion gain /
    length, damping)."""
    base = asdict(rmp) if isinstance(rmp, RmpSettings) else dict(rmp or {})
    r = RmpSettings.of({**base, **overrides})
    from rmpl.rmp.leaves import GoalAttractor, JointLimitRMP, ReactiveRMP, RMPflow

    jl = JointLimitRMP() if r.joint_limits else JointLimitRMP(scale=0.0)
    leaf = None
    if r.collision:
        from rmpl.rmp.collision import CollisionLeaf, CollisionRMP

        leaf = CollisionLeaf(
            CollisionRMP(
                scale=r.collision_metric,
                radius=r.collision_radius,
                gain=r.collision_gain,
                accel_length=r.collision_length,
                damping=r.collision_damping,
            )
        )
    return RMPflow(
        collision=leaf,
        baseline=r.baseline,
        attractor=GoalAttractor(
            kind=r.baseline_kind,
            gain=r.baseline_gain,
            damping=r.baseline_damping,
            scale=r.baseline_metric,
            near_boost=r.baseline_near_boost,
            near_length=r.baseline_near_length,
        ),
        reactive=ReactiveRMP(
            action_scale=r.action_scale, damping=r.reactive_damping, scale=r.reactive_metric
        ),
        joint_limits=jl,
    )


def make_stack(
    task: TaskConfig,
    *,
    rmp: RmpSettings | dict,
    obs: ObsSettings = STATE,
    reading: Reading | None = None,
    vae=None,
    readout=None,
    perceived_radius: float | None = None,
    seed: int = 0,
    device: str | torch.device = "cpu",
) -> TransformedEnv:
    """The env the agent acts in: action = residual in [-1, 1]^7, ``"observation"`` for the actor.

    ``rmp``: the tree (:class:`rmpl.settings.RmpSettings`, or a dict of its settings); ``obs``:
    what the actor and critic read (:class:`rmpl.settings.ObsSettings`; default the relative
    privileged state), with ``vae`` for ``obs.kind=vision`` and ``readout`` (a
    :class:`rmpl.perception.readout.LatentReadout`, or a
    :class:`rmpl.perception.set_cnn.SetPerception`) for ``obs.readout``, read as ``reading``
    says (:class:`rmpl.settings.Reading`; default the readout of every image;
    :func:`rmpl.obs.observation_transforms`). ``perceived_radius`` (m; a tree with
    ``rmp.collision`` and a readout): the collision leaf avoids spheres of that radius at the
    readout's positions (:class:`rmpl.perception.readout.PerceivedObstacles`, stretched by
    ``reading.depth_margin``) instead of the simulator's obstacles. ``seed``: the env's scenes
    and the readout's per-episode noise."""
    from rmpl.rmp.transform import RMPflowTransform

    rmp = RmpSettings.of(rmp)
    reading = Reading() if reading is None else reading
    base = make_env(task, seed=seed, device="cpu")
    perceived = perceived_radius is not None
    if perceived and (readout is None or not rmp.collision):
        raise ValueError("perceived obstacles need a readout and a tree with a collision leaf")
    ob_key = "obstacles_perceived" if perceived else "obstacles"
    tree = make_rmpflow(rmp)
    transforms = [RMPflowTransform(tree, ctrl_cost=rmp.ctrl_cost, obstacles_key=ob_key)]
    if obs.kind == "vision":
        if vae is None:
            raise ValueError("obs.kind=vision needs a VAE (see rmpl.vision)")
        from rmpl.vision.transform import VAEEncoderTransform

        transforms.append(VAEEncoderTransform(vae, in_key="pixels", out_key="z"))
    transforms += observation_transforms(obs, reading, readout=readout, seed=seed)
    if perceived:
        from rmpl.perception.readout import PerceivedObstacles

        transforms.append(
            PerceivedObstacles(
                readout.num_slots, perceived_radius, depth_margin=reading.depth_margin
            )
        )
    env = TransformedEnv(base, Compose(*transforms))
    if str(device) != "cpu":
        from torchrl.envs import DeviceCastTransform

        env.append_transform(DeviceCastTransform(device, "cpu"))
    return env
