"""Builders of the full env stack, one way through (docs/architecture.md)::

    ReachAvoidEnv (qdd in)  ->  RMPflowTransform (residual a in, qdd out, + r_ctrl)
                            ->  [VAEEncoderTransform: pixels -> z]  ->  [LatentReadoutTransform]
                            ->  [RelativeFeatures]
                            ->  CatTensors -> "observation"

Every builder takes typed settings (:mod:`rmpl.settings`) or explicit arguments; only the
entry points read the Hydra config.
"""

from __future__ import annotations

import torch
from torchrl.envs import Compose, TransformedEnv

from rmpl.env import TaskConfig, make_env
from rmpl.obs import observation_transforms
from rmpl.settings import ObsSettings, Reading, RmpSettings

# the default observation of make_stack: the relative privileged state
STATE = ObsSettings(kind="state", relative=True)


def make_rmpflow(
    *,
    baseline: bool,
    baseline_kind: str = "paper",
    baseline_gain: float | None = 4.0,
    baseline_damping: float | None = 4.0,
    baseline_metric: float = 1.0,
    baseline_near_boost: float = 0.0,
    baseline_near_length: float = 0.1,
    action_scale: float = 3.0,
    reactive_metric: float = 1.0,
    reactive_damping: float = 0.5,
    joint_limits: bool = True,
    collision: bool = False,
    collision_metric: float = 10.0,
    collision_radius: float = 0.1,
    collision_gain: float = 2.0,
    collision_length: float = 0.02,
    collision_damping: float = 4.0,
):
    """The RMP tree; ``collision=True`` adds the analytic collision-avoidance leaf
    (:mod:`rmpl.rmp.collision`: scale, influence radius, repulsion gain / length, damping)."""
    from rmpl.rmp.leaves import GoalAttractor, JointLimitRMP, ReactiveRMP, RMPflow

    jl = JointLimitRMP() if joint_limits else JointLimitRMP(scale=0.0)
    leaf = None
    if collision:
        from rmpl.rmp.collision import CollisionLeaf, CollisionRMP

        leaf = CollisionLeaf(
            CollisionRMP(
                scale=collision_metric,
                radius=collision_radius,
                gain=collision_gain,
                accel_length=collision_length,
                damping=collision_damping,
            )
        )
    return RMPflow(
        collision=leaf,
        baseline=baseline,
        attractor=GoalAttractor(
            kind=baseline_kind,
            gain=baseline_gain,
            damping=baseline_damping,
            scale=baseline_metric,
            near_boost=baseline_near_boost,
            near_length=baseline_near_length,
        ),
        reactive=ReactiveRMP(
            action_scale=action_scale, damping=reactive_damping, scale=reactive_metric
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
    tree = make_rmpflow(**rmp.tree())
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
