"""Builders of the full env stack, one way through (docs/architecture.md)::

    ReachAvoidEnv (qdd in)  ->  RMPflowTransform (residual a in, qdd out, + r_ctrl)
                            ->  [VAEEncoderTransform: pixels -> z]  ->  [LatentReadoutTransform]
                            ->  [RelativeFeatures]
                            ->  CatTensors -> "observation"

Every builder takes explicit arguments; only the entry points read the Hydra config.
"""

from __future__ import annotations

import torch
from torchrl.envs import Compose, TransformedEnv

from rmpl.env import TaskConfig, make_env
from rmpl.obs import observation_transforms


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
    rmp: dict,
    obs_kind: str,
    relative: bool,
    vae=None,
    seed: int = 0,
    device: str | torch.device = "cpu",
    obstacle_padding: str = "zeros",
    obstacle_velocity: bool = False,
    critic: str = "same",
    obstacle_noise: float = 0.0,
    readout=None,
    readout_truth: bool = False,
    readout_noise: float = 0.0,
    obstacle_features: str = "full",
    actor_latent: bool = True,
    perceived_radius: float | None = None,
    clearance_radius: float = 0.06,
    readout_hold: bool = False,
    readout_padding: str = "zeros",
    depth_margin: float = 0.0,
    depth_side: str = "both",
) -> TransformedEnv:
    """The env the agent acts in: action = residual in [-1, 1]^7, ``"observation"`` for the actor.

    ``obstacle_padding``: how empty obstacle slots enter a state observation;
    ``obstacle_velocity``: whether it carries the obstacles' velocities; ``obstacle_features``
    (state): ``position`` hides the obstacles' size and shape, ``clearance`` (state, or vision
    with a readout: to spheres of ``clearance_radius`` m at its positions) replaces the slots by
    the arm's clearance to the obstacle set (:class:`rmpl.obs.ClearanceFeatures`); ``critic="privileged"``
    (vision): also ``"critic_observation"``, the privileged state for an asymmetric critic;
    ``obstacle_noise`` (m, state): the policy reads obstacle positions off by a per-episode
    Gaussian offset (:class:`rmpl.obs.ObstacleNoise`, a diagnostic); ``readout`` (vision): the
    positions read off z join the observation (``actor_latent=False``: in place of z)
    (:mod:`rmpl.perception.readout`; ``readout_truth``:
    the simulator's positions instead, each moved per episode by ``readout_noise`` m per axis;
    ``readout_hold``, ``readout_padding``: :class:`rmpl.perception.readout.LatentReadoutTransform`'s
    ``hold`` and ``padding``) (:mod:`rmpl.obs`). ``perceived_radius`` (m; a tree with
    ``rmp["collision"]`` and a readout): the collision leaf avoids spheres of that radius at the readout's positions
    (:class:`rmpl.perception.readout.PerceivedObstacles`) instead of the simulator's obstacles;
    ``depth_margin`` (m) stretches each perceived sphere, the leaf's and the clearance
    features', along the front camera's ray (a deployment margin; ``eval.depth_margin``), on both
    sides of the perceived position or (``depth_side="near"``) only towards the camera."""
    from rmpl.rmp.transform import RMPflowTransform

    rmp = dict(rmp)
    ctrl_cost = rmp.pop("ctrl_cost", 0.05)
    base = make_env(task, seed=seed, device="cpu")
    perceived = perceived_radius is not None
    if perceived and (readout is None or not rmp.get("collision")):
        raise ValueError("perceived obstacles need a readout and a tree with a collision leaf")
    ob_key = "obstacles_perceived" if perceived else "obstacles"
    transforms = [RMPflowTransform(make_rmpflow(**rmp), ctrl_cost=ctrl_cost, obstacles_key=ob_key)]
    if obs_kind == "vision":
        if vae is None:
            raise ValueError("obs.kind=vision needs a VAE (see rmpl.vision)")
        from rmpl.vision.transform import VAEEncoderTransform

        transforms.append(VAEEncoderTransform(vae, in_key="pixels", out_key="z"))
    transforms += observation_transforms(
        obs_kind, relative, obstacle_padding, obstacle_velocity, critic=critic,
        obstacle_noise=obstacle_noise, noise_seed=seed, readout=readout,
        readout_truth=readout_truth, readout_noise=readout_noise,
        obstacle_features=obstacle_features, actor_latent=actor_latent,
        clearance_radius=clearance_radius, readout_hold=readout_hold,
        readout_padding=readout_padding, depth_margin=depth_margin, depth_side=depth_side,
    )  # fmt: skip
    if perceived:
        from rmpl.perception.readout import PerceivedObstacles

        transforms.append(
            PerceivedObstacles(
                readout.num_slots,
                perceived_radius,
                depth_margin=depth_margin,
                depth_side=depth_side,
            )
        )
    env = TransformedEnv(base, Compose(*transforms))
    if str(device) != "cpu":
        from torchrl.envs import DeviceCastTransform

        env.append_transform(DeviceCastTransform(device, "cpu"))
    return env
