"""TD3 update step (Fujimoto et al. 2018) on TorchRL's ``TD3Loss``, with PER weights and priorities.

For a sampled batch ``(s, a, r, s', d)`` (``d`` = ``("next", "terminated")``; ``m`` =
``"steps_to_next_obs"`` for n-step transitions, else 1, as in TorchRL's TD(0) estimator), twin
critics ``Q_1, Q_2`` with target copies ``Q'_k``, actor ``pi`` with target ``pi'``::

    eps   = clip(N(0, sigma_p^2 I), -c, c)                      sigma_p = 0.2, c = 0.5
    a'    = clip(pi'(s') + eps, low, high)
    y     = r + gamma^m (1 - d) min_k Q'_k(s', a')                (no gradient)
    l_i   = sum_k (Q_k(s_i, a_i) - y_i)^2                         (loss_function "l2")
    L_Q   = (1/B) sum_i w_i l_i                                   w_i: PER importance weights

The weighted estimator is the PER paper's (Schaul et al. 2016, Alg. 1): ``w_i = (N P(i))^-beta /
max_j w_j``, which TorchRL's sampler returns as ``"priority_weight"`` (``(p_i / p_min)^-beta``).
It is not TorchRL's own ``reduction="mean"`` with weights, ``sum w_i l_i / sum w_i``; so the loss
is built with ``reduction="none"`` and ``use_prioritized_weights=False`` and weighted here. Without
``"priority_weight"`` in the batch (uniform replay) ``w_i = 1``.

The priority written back under ``"td_error"`` is ``|delta_i| = max_k |Q_k(s_i, a_i) - y_i|``
(PER uses ``|delta|``; the max over the twin follows LAP, Fujimoto et al. 2020). TorchRL's
``TD3Loss`` writes ``delta^2``, which with ``alpha = 0.6`` would behave like ``alpha = 1.2``.
The sampler then stores ``(|delta| + eps)^alpha``.

Every ``policy_delay``-th call (TD3's delayed update) also, after the critic step::

    L_pi = -w_Q mean_i Q_1(s_i, pi(s_i)) / n_Q + actor_l2 mean_ij pi_ij(s_i)^2
           + bc_weight sum_i m_i mean_j (pi_ij(s_i) - a^demo_ij)^2 / max(1, sum_i m_i)
    theta' <- tau theta + (1 - tau) theta'         (actor and both critics, tau = 0.005)

with ``n_Q = 1`` or, with ``normalize_q``, ``n_Q = mean_i |Q_1(s_i, pi(s_i))|`` (no gradient;
TD3+BC, Fujimoto & Gu 2021), ``m_i`` the ``"is_demo"`` flag and ``a^demo`` the ``"demo_action"``
entry (both only read when ``bc_weight > 0``). The actor loss is not importance-weighted (PER
corrects the bias of the value target; the policy gradient is taken over the sampled states).
``w_Q`` (attribute ``q_weight``, default 1) lets a schedule bring the value term in gradually
(``algo.q_weight_ramp`` in :mod:`rmpl.train`). The defaults ``bc_weight = actor_l2 = 0``,
``normalize_q = False``, ``w_Q = 1`` are the paper's TD3.

This module's :class:`TD3Updater` computes both losses with TorchRL's ``TD3Loss.value_loss`` /
``actor_loss``, autograd, ``torch.optim.Adam`` and TorchRL's ``SoftUpdate`` (``algo.update_path=torchrl``).
:mod:`rmpl.td3_fast` has the same equations with the forward and backward of the two MLPs written
out (``algo.update_path=fast``, the default: about 1.7x faster on CPU, ``python -m rmpl.bench train``);
it subclasses :class:`TD3Updater` (same optimisers, state and schedule) and a test checks it
against ``TD3Loss`` on the same batches (tests/test_td3_fast.py). ``TD3Loss`` hands the critic
only the actor's keys, so an asymmetric critic (``"critic_observation"``,
:func:`rmpl.agent.make_critic`) needs the fast path.

Subnormal floats. A ReLU unit that stays inactive gets exactly zero gradients, and Adam's first
moment of its weights then decays as ``m <- beta_1 m`` (0.9 per update): after about 800 updates
it falls below ``2^-126 ~ 1.2e-38`` into the subnormal range, where x86 CPUs take a microcode
assist for every operation. In a real run (``sweeps/study/abl_default_s1``, 60k steps) 41 % of the
critics' hidden-layer ``exp_avg`` entries were subnormal, and a whole update in that state took
6.7 ms instead of 4.6 ms (``python -m rmpl.bench train --checkpoint PATH``): the fused Adam step
alone ran about 7x slower. With ``flush_denormal=True`` (default) every update
runs with the CPU's flush-to-zero / denormals-are-zero modes on (``torch.set_flush_denormal``,
restored afterwards): a subnormal reads and writes as 0. What that changes numerically is below
anything Adam can express: such an ``m`` moves its weight by at most ``lr m / (sqrt(v) + eps) <
1e-3 * 1.2e-38 / 1e-8 ~ 1e-33``, far under a weight's rounding step. It is a CPU setting; CUDA
is unaffected.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import TensorSpec
from torchrl.objectives import SoftUpdate, TD3Loss, ValueEstimators

from rmpl.memory import sample_batch, write_priorities

__all__ = ["TD3Updater", "make_td3_loss"]

# a subnormal double and 1.0 as variables (a literal product would be folded at compile time)
_SUBNORMAL, _ONE = 1e-310, 1.0


def flush_denormal_enabled() -> bool:
    """Whether this thread's CPU flushes subnormals to zero now (DAZ: a subnormal reads as 0)."""
    return _SUBNORMAL * _ONE == 0.0


def _fresh_copy(critic: TensorDictModule) -> TensorDictModule:
    twin = copy.deepcopy(critic)
    for m in twin.modules():
        if isinstance(m, nn.Linear):
            m.reset_parameters()
    return twin


def make_td3_loss(
    actor: TensorDictModule,
    critic: TensorDictModule | Sequence[TensorDictModule],
    action_spec: TensorSpec,
    *,
    gamma: float = 0.99,
    policy_noise: float = 0.2,
    noise_clip: float = 0.5,
    loss_function: str = "l2",
    delay_actor: bool = True,
    delay_value: bool = True,
) -> TD3Loss:
    """TorchRL ``TD3Loss`` with a TD(0) target and per-sample outputs (weighting: module doc).

    ``critic`` is one critic (a second, independently initialised copy is made with the standard
    ``nn.Linear`` init) or a list of two. The actor's parameters are shared with the loss, so the
    collection policy follows training; TorchRL stacks the critics' parameters into new tensors,
    and the critic modules passed in are re-pointed at their slices (``critic(td)`` is the
    trained ``Q_1``, read-only: train through the updater). ``loss_function`` defaults to ``"l2"`` (TD3's MSE; TorchRL's
    default is smooth L1).
    """
    critics = list(critic) if isinstance(critic, (list, tuple)) else [critic, _fresh_copy(critic)]
    loss = TD3Loss(
        actor,
        critics,
        action_spec=action_spec,
        num_qvalue_nets=len(critics),
        policy_noise=policy_noise,
        noise_clip=noise_clip,
        loss_function=loss_function,
        delay_actor=delay_actor,
        delay_qvalue=delay_value,
        reduction="none",
        use_prioritized_weights=False,
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=gamma)
    # TD3Loss trains stacked copies; keep each critic module passed in a live view of its member
    # so that ``critic(td)`` evaluates the trained Q_k (for logging Q values).
    stacked = loss.qvalue_network_params
    with torch.no_grad():
        for k, c in enumerate(critics):
            for name, p in c.named_parameters():
                p.data = stacked.get(tuple(name.split(".")))[k]
    return loss


class TD3Updater:
    """Optimisers, delayed actor step, Polyak targets and PER priorities around a ``TD3Loss``.

    The update itself is TorchRL's (``TD3Loss.value_loss`` / ``actor_loss``, autograd,
    ``Adam.step``, ``SoftUpdate``); :class:`rmpl.td3_fast.FastTD3Updater` replaces just that
    (:meth:`_step`, :meth:`_update_targets`) and keeps everything else of this class.

    Args:
        loss_module: from :func:`make_td3_loss` (``reduction="none"``).
        lr_actor, lr_critic: Adam learning rates (paper: 1e-3).
        policy_delay: actor and target update every this many calls (TD3: 2).
        tau: Polyak factor of the target networks (TD3: 0.005).
        bc_weight, actor_l2, normalize_q: actor-loss extras (module docstring); defaults = TD3.
        fused: fused Adam kernels (about 3x faster on CPU than the default for-each Adam).
        priority_key, weight_key: where priorities are written and IS weights read.
        flush_denormal: run each update with flush-to-zero on (module docstring, "Subnormal
            floats"; about 7x faster Adam steps late in a run); the caller's setting is restored.
        matmul_precision: ``"ieee"`` (fp32, default) or ``"bf16"``: during the update, oneDNN
            rounds the inputs of fp32 matrix products to bfloat16 (fp32 accumulation and
            outputs, about 0.2 % relative error per product; parameters, gradients and Adam stay
            fp32). About 2.3x faster 500x500 products on CPUs with AMX/AVX512-BF16; opt-in, since
            it departs from the paper's fp32 numerics.
    """

    path = "torchrl"  # the ``algo.update_path`` value that selects this implementation

    def __init__(
        self,
        loss_module: TD3Loss,
        lr_actor: float = 1e-3,
        lr_critic: float = 1e-3,
        policy_delay: int = 2,
        tau: float = 0.005,
        *,
        bc_weight: float = 0.0,
        actor_l2: float = 0.0,
        normalize_q: bool = False,
        fused: bool = True,
        priority_key: str = "td_error",
        weight_key: str = "priority_weight",
        flush_denormal: bool = True,
        matmul_precision: str = "ieee",
    ) -> None:
        if loss_module.reduction != "none" or loss_module.use_prioritized_weights is not False:
            raise ValueError(
                "build the loss with make_td3_loss (reduction='none', no TorchRL weights)"
            )
        self.loss = loss_module
        self.policy_delay = int(policy_delay)
        self.tau = float(tau)
        self.bc_weight = float(bc_weight)
        self.actor_l2 = float(actor_l2)
        self.normalize_q = bool(normalize_q)
        self.q_weight = 1.0  # w_Q (module docstring); set by a schedule, not saved
        self.priority_key = priority_key
        self.weight_key = weight_key
        self.num_updates = 0
        self.gamma = float(loss_module.value_estimator.gamma)
        if matmul_precision not in ("ieee", "bf16"):
            raise ValueError(f"matmul_precision must be 'ieee' or 'bf16', got {matmul_precision!r}")
        self.matmul_precision = matmul_precision
        self.flush_denormal = bool(flush_denormal)
        self._check_networks(loss_module)

        lm = loss_module
        self._actor_params = [
            p for p in lm.actor_network_params.values(True, True) if p.requires_grad
        ]
        self._critic_params = list(lm.qvalue_network_params.values(True, True))
        self.actor_optim = torch.optim.Adam(self._actor_params, lr=lr_actor, fused=fused)
        self.critic_optim = torch.optim.Adam(self._critic_params, lr=lr_critic, fused=fused)
        self._soft = SoftUpdate(lm, tau=self.tau) if (lm.delay_actor or lm.delay_qvalue) else None

    def _check_networks(self, lm: TD3Loss) -> None:
        if lm.qvalue_network.in_keys[0] != lm.actor_network.in_keys[0]:
            # TD3Loss passes the critic only the actor's next-step keys
            raise ValueError(
                "an asymmetric critic (its own observation key) needs the fast path "
                "(rmpl.td3_fast.FastTD3Updater)"
            )

    # ------------------------------------------------------------------ public API
    def update(self, batch: TensorDictBase, actor: bool = True) -> dict[str, float]:
        """One TD3 iteration on ``batch``; writes ``batch[priority_key] = |delta|`` (shape ``(B,)``).

        Returns ``loss_qvalue`` (weighted critic loss), ``td_error`` (mean ``|delta|``) and, on
        actor steps, ``loss_actor`` (the full actor loss) and ``q_actor`` (mean ``Q_1(s, pi(s))``).
        ``actor=False`` (critic warm-up) trains the critics only; the targets still follow every
        ``policy_delay`` updates.
        """
        self.num_updates += 1
        delayed = self.num_updates % self.policy_delay == 0
        ftz = self.flush_denormal and not flush_denormal_enabled()
        if ftz:
            torch.set_flush_denormal(True)
        try:
            if self.matmul_precision == "ieee":
                out = self._step(batch, actor and delayed)
            else:
                flags = torch.backends.mkldnn.matmul
                prev = flags.fp32_precision
                flags.fp32_precision = self.matmul_precision
                try:
                    out = self._step(batch, actor and delayed)
                finally:
                    flags.fp32_precision = prev
            if delayed and not actor:
                with torch.no_grad():
                    self._update_targets()
        finally:
            if ftz:
                torch.set_flush_denormal(False)
        return out

    def train_step(self, replay, actor: bool = True) -> dict[str, float]:
        """Sample from ``replay``, :meth:`update`, and write the new priorities back (if PER)."""
        batch = sample_batch(replay)
        out = self.update(batch, actor=actor)
        write_priorities(replay, batch)
        return out

    def state_dict(self) -> dict:
        return {
            "loss": self.loss.state_dict(),
            "actor_optim": self.actor_optim.state_dict(),
            "critic_optim": self.critic_optim.state_dict(),
            "num_updates": self.num_updates,
        }

    def load_state_dict(self, state: dict) -> None:
        """Copies values in place (parameters keep their identity; nothing aliases ``state``)."""
        with torch.no_grad():
            self.loss.load_state_dict(state["loss"])
        # Optimizer.load_state_dict keeps same-device tensors by reference: copy them first
        self.actor_optim.load_state_dict(copy.deepcopy(state["actor_optim"]))
        self.critic_optim.load_state_dict(copy.deepcopy(state["critic_optim"]))
        self.num_updates = int(state["num_updates"])

    # ------------------------------------------------------------------ shared pieces
    def _weights(self, batch: TensorDictBase) -> torch.Tensor | None:
        w = batch.get(self.weight_key, None)
        return None if w is None else w.reshape(-1)

    def _actor_extras(self, batch: TensorDictBase, action: torch.Tensor, q1: torch.Tensor):
        """Actor loss from ``Q_1(s, pi(s))`` (B,) and ``pi(s)`` (B, A) (module docstring)."""
        loss = -self.q_weight * q1.mean()
        if self.normalize_q:
            loss = loss / q1.detach().abs().mean().clamp_min(1e-6)
        if self.actor_l2 > 0:
            loss = loss + self.actor_l2 * action.pow(2).mean()
        if self.bc_weight > 0:
            m = batch.get("is_demo").reshape(-1).to(action.dtype)
            err = (action - batch.get("demo_action")).pow(2).mean(-1)
            loss = loss + self.bc_weight * (m * err).sum() / m.sum().clamp_min(1.0)
        return loss

    # ------------------------------------------------------------------ the update (TorchRL)
    def _update_targets(self) -> None:
        if self._soft is not None:
            self._soft.step()

    def _step(self, batch: TensorDictBase, actor_step: bool) -> dict[str, float]:
        lm = self.loss
        w = self._weights(batch)
        per_sample, meta = lm.value_loss(batch)
        loss_q = (per_sample * w).mean() if w is not None else per_sample.mean()
        self.critic_optim.zero_grad(set_to_none=True)
        loss_q.backward()
        self.critic_optim.step()
        # TD3Loss's td_error is delta^2 per critic; PER wants |delta| (module docstring)
        delta = meta["td_error"].detach().amax(0).sqrt()
        batch.set(self.priority_key, delta)
        out = {"loss_qvalue": loss_q.item(), "td_error": delta.mean().item()}
        if actor_step:
            neg_q1, meta_a = lm.actor_loss(batch)
            q1 = -neg_q1
            if self.bc_weight > 0 or self.actor_l2 > 0:
                a_pi = lm.actor_network(batch.select(*lm.actor_network.in_keys).clone(False))
                a_pi = a_pi.get("action")
            else:
                a_pi = None
            loss_a = self._actor_extras(batch, a_pi, q1)
            self.actor_optim.zero_grad(set_to_none=True)
            loss_a.backward()
            self.actor_optim.step()
            self._update_targets()
            out["loss_actor"] = loss_a.item()
            out["q_actor"] = meta_a["state_action_value_actor"][0].mean().item()
        return out
