"""TD3 actor, twin-critic member and exploration policy built from TorchRL specs.

Shapes come from the specs, never from a config: the observation width is the last dimension of
the observation spec (a flat ``"observation"`` vector), the action width and bounds come from the
``Bounded`` action spec.

Actor (paper, appendix "Reinforcement Learning": two hidden layers of 100, Tanh everywhere)::

    h_0 = s,   h_{k+1} = tanh(W_k h_k + b_k)          (hidden activation, Tanh by default)
    pi(s) = c + r * tanh(W_L h_L + b_L),   c = (high + low) / 2,   r = (high - low) / 2

so ``pi(s)`` lies in the open box ``(low, high)``; for the residual action box [-1, 1]^7 the
affine map is the identity.

Critic (two hidden layers of 500, ReLU, linear output)::

    Q(s, a) = W_L relu(... relu(W_0 [s; a] + b_0) ...) + b_L

``TD3Loss`` stacks two independently initialised copies of it into the twin critic.

Exploration: ``a = proj(pi(s) + sigma_t * eps)``, ``eps ~ N(0, I)`` (TorchRL
``AdditiveGaussianModule``), with ``sigma_t`` annealed linearly from ``sigma_init`` to
``sigma_end`` over ``annealing_num_steps`` calls of ``step()`` and ``proj`` the clip to the
action box. The optional Ornstein-Uhlenbeck alternative replaces ``eps`` by the process
``x_{t+1} = x_t - theta x_t dt + sigma_ou sqrt(dt) xi_t`` (reset to 0 where ``"is_init"`` is
set; add TorchRL's ``InitTracker`` transform to the env) scaled by the same ``sigma_t``.
``sigma_ou = sqrt(2 theta - theta^2 dt)`` makes the stationary standard deviation of ``x``
exactly 1, since ``Var[x] = sigma_ou^2 dt / (1 - (1 - theta dt)^2)``, so ``sigma_t`` means the
same in both modes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, Composite, TensorSpec
from torchrl.modules import AdditiveGaussianModule, OrnsteinUhlenbeckProcessModule, ValueOperator

__all__ = [
    "ActorNet",
    "CriticNet",
    "ExplorationPolicy",
    "make_actor",
    "make_critic",
    "make_exploration",
    "ou_unit_sigma",
]


def _last_dim(spec: TensorSpec, key: str) -> int:
    if isinstance(spec, Composite):
        spec = spec[key]
    if len(spec.shape) < 1:
        raise ValueError(f"spec for {key!r} must have a feature dimension, got shape {spec.shape}")
    return int(spec.shape[-1])


def _action_box(action_spec: TensorSpec) -> tuple[torch.Tensor, torch.Tensor]:
    if isinstance(action_spec, Composite):
        action_spec = action_spec["action"]
    if not isinstance(action_spec, Bounded):
        raise TypeError(f"the action spec must be Bounded, got {type(action_spec).__name__}")
    low = action_spec.space.low.detach().to(torch.float32).reshape(-1)
    high = action_spec.space.high.detach().to(torch.float32).reshape(-1)
    if not torch.all(high > low):
        raise ValueError("action spec needs high > low in every dimension")
    return low, high


def _linears(sizes: Sequence[int]) -> nn.ModuleList:
    return nn.ModuleList(nn.Linear(i, o) for i, o in zip(sizes[:-1], sizes[1:]))


class ActorNet(nn.Module):
    """Deterministic policy ``pi(s) = c + r * tanh(MLP(s))`` (see module docstring).

    ``layers`` (``nn.Linear`` in order) and ``act`` are read by the fast TD3 update in
    :mod:`rmpl.loss`; keep that structure if this class changes.
    """

    def __init__(
        self,
        obs_dim: int,
        action_low: torch.Tensor,
        action_high: torch.Tensor,
        hidden: Sequence[int] = (100, 100),
        activation: type[nn.Module] = nn.Tanh,
    ) -> None:
        super().__init__()
        act_dim = action_low.numel()
        self.layers = _linears([obs_dim, *hidden, act_dim])
        self.act = activation()
        self.register_buffer("loc", (action_high + action_low) / 2)
        self.register_buffer("scale", (action_high - action_low) / 2)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        x = observation
        for layer in self.layers[:-1]:
            x = self.act(layer(x))
        return torch.addcmul(self.loc, self.scale, torch.tanh(self.layers[-1](x)))


class CriticNet(nn.Module):
    """State-action value ``Q(s, a) = MLP([s; a])`` with a linear scalar output, shape ``(..., 1)``.

    ``layers`` (``nn.Linear`` in order) and ``act`` are read by the fast TD3 update in
    :mod:`rmpl.loss`; keep that structure if this class changes.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (500, 500),
        activation: type[nn.Module] = nn.ReLU,
    ) -> None:
        super().__init__()
        self.layers = _linears([obs_dim + act_dim, *hidden, 1])
        self.act = activation()

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        x = torch.cat([observation, action], -1)
        for layer in self.layers[:-1]:
            x = self.act(layer(x))
        return self.layers[-1](x)


def make_actor(
    observation_spec: TensorSpec,
    action_spec: TensorSpec,
    hidden: Sequence[int] = (100, 100),
    activation: type[nn.Module] = nn.Tanh,
) -> TensorDictModule:
    """Actor ``"observation" -> "action"`` with its output inside the Bounded action box.

    Args:
        observation_spec: spec of the flat observation vector, or a Composite holding it under
            ``"observation"``; its last dimension is the input width.
        action_spec: ``Bounded`` spec of the action (or a Composite with ``"action"``).
        hidden: hidden layer widths (paper: 100, 100).
        activation: hidden activation class (paper: Tanh); the output is always tanh-squashed.
    """
    low, high = _action_box(action_spec)
    net = ActorNet(_last_dim(observation_spec, "observation"), low, high, hidden, activation)
    return TensorDictModule(net, in_keys=["observation"], out_keys=["action"])


def make_critic(
    observation_spec: TensorSpec,
    action_spec: TensorSpec,
    hidden: Sequence[int] = (500, 500),
    activation: type[nn.Module] = nn.ReLU,
    obs_key: str = "observation",
) -> ValueOperator:
    """Critic ``(obs_key, "action") -> "state_action_value"`` (one member of the twin).

    ``obs_key="critic_observation"`` makes it asymmetric (Pinto et al. 2018): the critic reads
    the privileged state while the actor reads the image latent (``obs.critic=privileged``,
    :func:`rmpl.stack.make_stack`); it is only used in training, so the policy still acts from
    its own observation alone."""
    net = CriticNet(
        _last_dim(observation_spec, obs_key),
        _last_dim(action_spec, "action"),
        hidden,
        activation,
    )
    return ValueOperator(net, in_keys=[obs_key, "action"], out_keys=["state_action_value"])


def ou_unit_sigma(theta: float, dt: float) -> float:
    """OU diffusion ``sigma`` giving a stationary standard deviation of 1 (module docstring)."""
    return math.sqrt(2.0 * theta - theta * theta * dt)


class ExplorationPolicy(TensorDictSequential):
    """``TensorDictSequential(actor, noise)`` whose :meth:`step` anneals the noise scale."""

    @property
    def noise(self) -> AdditiveGaussianModule | OrnsteinUhlenbeckProcessModule:
        return self.module[-1]

    @property
    def sigma(self) -> float:
        """Current noise scale ``sigma_t``."""
        m = self.noise
        return float(m.sigma if isinstance(m, AdditiveGaussianModule) else m.eps)

    def step(self, frames: int = 1) -> None:
        """Advance the linear annealing of ``sigma_t`` by ``frames`` env steps."""
        m = self.noise
        n = max(int(m.annealing_num_steps), 1)
        lo = m.sigma_end if isinstance(m, AdditiveGaussianModule) else m.eps_end
        hi = m.sigma_init if isinstance(m, AdditiveGaussianModule) else m.eps_init
        cur = m.sigma if isinstance(m, AdditiveGaussianModule) else m.eps
        # closed form of `frames` calls of the TorchRL module's own step() (which loops in Python)
        with torch.no_grad():
            cur.copy_(torch.maximum(lo, cur - frames * (hi - lo) / n))


def make_exploration(
    actor: TensorDictModule,
    action_spec: TensorSpec,
    sigma_init: float = 0.5,
    sigma_end: float = 0.3,
    annealing_num_steps: int = 100_000,
    noise: str = "gaussian",
    ou_theta: float = 0.15,
    ou_dt: float = 1e-2,
) -> ExplorationPolicy:
    """Exploration policy ``actor`` + noise (paper: Gaussian, 0.5 -> 0.3).

    Args:
        actor: the deterministic actor (shared, not copied: the policy follows training).
        action_spec: Bounded action spec; noisy actions are projected (clipped) onto it.
        sigma_init, sigma_end, annealing_num_steps: linear schedule of ``sigma_t`` per ``step()``.
        noise: ``"gaussian"`` (``AdditiveGaussianModule``) or ``"ou"``
            (``OrnsteinUhlenbeckProcessModule``; needs an ``"is_init"`` entry, from TorchRL's
            ``InitTracker``, and writes ``"_ou_prev_noise"``/``"_ou_steps"`` into the tensordict,
            which the training loop should not store in the replay buffer).
        ou_theta, ou_dt: OU mean reversion and time step; the diffusion is set so that the
            process has unit stationary std (module docstring).

    Noise is only added under ``ExplorationType.RANDOM`` (TorchRL's default when unset); use
    ``set_exploration_type(ExplorationType.DETERMINISTIC)`` for evaluation.
    """
    if isinstance(action_spec, Composite):
        action_spec = action_spec["action"]
    if noise == "gaussian":
        module = AdditiveGaussianModule(
            spec=action_spec,
            sigma_init=float(sigma_init),
            sigma_end=float(sigma_end),
            annealing_num_steps=annealing_num_steps,
            action_key="action",
        )
    elif noise == "ou":
        module = OrnsteinUhlenbeckProcessModule(
            spec=action_spec,
            eps_init=float(sigma_init),
            eps_end=float(sigma_end),
            annealing_num_steps=annealing_num_steps,
            theta=ou_theta,
            sigma=ou_unit_sigma(ou_theta, ou_dt),
            dt=ou_dt,
            action_key="action",
            safe=True,
        )
    else:
        raise ValueError(f"noise must be 'gaussian' or 'ou', got {noise!r}")
    return ExplorationPolicy(actor, module)
