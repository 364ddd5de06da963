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

Two implementations of the same equations on the same parameter tensors: ``TD3Loss.value_loss``
/ ``actor_loss`` with autograd and TorchRL's ``SoftUpdate`` (``fast=False``, the reference), and a
fast path (default) with the forward and backward of the two MLPs written out -- the twin critic as
batched matrix products over a leading dimension of 2 (``torch.baddbmm``), the actor term through
``Q_1`` only, no autograd graph, the fused Adam kernel without ``Optimizer.step``'s bookkeeping
and ``torch._foreach_lerp_`` Polyak averaging; weight gradients are written in place into ``.grad``
buffers allocated once (``out=``), and the twin's shared input is broadcast, not copied. The
critic reads its own input key (``in_keys[0]`` of the critic; ``"critic_observation"`` for an
asymmetric critic, :func:`rmpl.agent.make_critic`), the actor its own. The tests check that both
give the same losses, gradients and parameters, and both against TD3 computed by hand.

The GEMMs of the 500-wide critic layers are most of the cost on CPU (about 2.5 of ~4.5 ms at batch
64 on one core here); ``matmul_precision="bf16"`` (opt-in) runs them with bfloat16 inputs.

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
import torch.nn.functional as F
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import TensorSpec
from torchrl.objectives import SoftUpdate, TD3Loss, ValueEstimators

from rmpl.agent import ActorNet, CriticNet
from rmpl.memory import sample_batch, write_priorities

__all__ = ["TD3Updater", "make_td3_loss"]

_DISTANCE = {"l2": F.mse_loss, "l1": F.l1_loss, "smooth_l1": F.smooth_l1_loss}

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


def _linear_params(params: TensorDictBase, module: nn.Module) -> list[tuple[torch.Tensor, ...]]:
    """(weight, bias) of each ``nn.Linear`` of ``module`` in order, read from a loss's params."""
    out = []
    for name, m in module.named_modules():
        if isinstance(m, nn.Linear):
            path = tuple(name.split("."))
            w, b = params.get((*path, "weight"), None), params.get((*path, "bias"), None)
            if w is None or b is None:
                raise KeyError(f"no parameters for layer {name!r} in the loss module")
            out.append((w, b))
    return out


# ---------------------------------------------------------------------------------------------
# Fast path: forward and hand-written backward of the two MLPs (no autograd graph). Hidden
# activations act on their output h; their derivative is written in terms of h.
_ACT = {
    # aten's fused backward kernels: ``torch.where(h > 0, g, 0)`` is ~25x slower on CPU here
    nn.ReLU: (torch.relu, lambda g, h: torch.ops.aten.threshold_backward(g, h, 0.0)),
    nn.Tanh: (torch.tanh, lambda g, h: torch.ops.aten.tanh_backward(g, h)),
}


def _act_pair(module: nn.Module):
    for cls, pair in _ACT.items():
        if type(module) is cls:
            return pair
    return None


def _mlp_forward(x, layers, act):
    """Single MLP: hidden outputs ``hs`` (B, H_i) and last pre-activation (B, out)."""
    hs = []
    for w, b in layers[:-1]:
        x = act(torch.addmm(b, x, w.t()))
        hs.append(x)
    w, b = layers[-1]
    return torch.addmm(b, x, w.t()), hs


def _mlp_backward(x, layers, hs, g, dact, weights=True, in_cols=None, out=None):
    """Given ``g = dL/d(last pre-activation)`` return ``([(dW, db)] or None, dL/dx[:, in_cols])``.

    ``out``: [(dW, db)] buffers to write the weight gradients into (persistent ``.grad``
    tensors: a fresh 2 MB result per product would be page-faulted in on every update)."""
    grads = [None] * len(layers)
    for i in range(len(layers) - 1, -1, -1):
        w, _ = layers[i]
        h_in = hs[i - 1] if i > 0 else x
        if weights:
            if out is None:
                grads[i] = (torch.mm(g.t(), h_in), g.sum(0))
            else:
                gw, gb = out[i]
                grads[i] = (torch.mm(g.t(), h_in, out=gw), torch.sum(g, 0, out=gb))
        if i > 0:
            g = dact(torch.mm(g, w), hs[i - 1])
        elif in_cols is not None:
            g = torch.mm(g, w[:, in_cols])
        else:
            g = None
    return (grads if weights else None), g


def _twin_forward(x, layers, act):
    """K stacked critics on a shared input ``x`` (B, in): ``q`` (K, B) and hidden outputs.

    Every layer is one batched product over the leading K (the shared input is broadcast, not
    copied), so each hidden output is a contiguous (K, B, H) tensor."""
    w, b = layers[0]
    k = w.shape[0]
    h = act(torch.baddbmm(b.unsqueeze(1), x.expand(k, *x.shape), w.transpose(1, 2)))
    hs = [h]
    for w, b in layers[1:-1]:
        h = act(torch.baddbmm(b.unsqueeze(1), h, w.transpose(1, 2)))
        hs.append(h)
    w, b = layers[-1]
    return torch.baddbmm(b.unsqueeze(1), h, w.transpose(1, 2)).squeeze(-1), hs


def _twin_backward(x, layers, hs, gq, dact, out=None):
    """``[(dW, db)]`` of ``sum(gq * q)`` in the stacked layouts, ``gq`` (K, B); written into the
    ``out`` buffers [(dW, db)] when given (see :func:`_mlp_backward`)."""
    if out is None:
        out = [(torch.empty_like(w), torch.empty_like(b)) for w, b in layers]
    w, _ = layers[-1]  # (K, 1, H)
    gw, gb = out[-1]
    torch.bmm(gq.unsqueeze(1), hs[-1], out=gw)
    torch.sum(gq, 1, keepdim=True, out=gb)
    g = gq.unsqueeze(-1) * w  # dL/dh_last, (K, B, H)
    for i in range(len(layers) - 2, 0, -1):
        gz = dact(g, hs[i])
        w, _ = layers[i]
        gw, gb = out[i]
        torch.bmm(gz.transpose(1, 2), hs[i - 1], out=gw)
        torch.sum(gz, 1, out=gb)
        g = torch.bmm(gz, w)
    gz = dact(g, hs[0])  # (K, B, H0)
    gw, gb = out[0]
    torch.bmm(gz.transpose(1, 2), x.expand(gz.shape[0], *x.shape), out=gw)
    torch.sum(gz, 1, out=gb)
    return out


def _adam_step(opt: torch.optim.Optimizer) -> None:
    """``opt.step()`` for a fused, single-group, plain Adam, minus ``Optimizer.step``'s Python
    bookkeeping (about 0.1 ms per call at these sizes): the same ``torch._fused_adam_`` kernel on
    the optimizer's own state, so ``state_dict`` / ``load_state_dict`` stay valid. Falls back to
    ``opt.step()`` for anything else and to initialise the state on the first call."""
    group = opt.param_groups[0]
    params = group["params"]
    if (
        len(opt.param_groups) != 1
        or not group.get("fused")
        or group["amsgrad"]
        or group["maximize"]
        or group.get("decoupled_weight_decay", False)
        or torch.is_tensor(group["lr"])
        or any(p not in opt.state for p in params)
    ):
        opt.step()
        return
    states = [opt.state[p] for p in params]
    steps = [s["step"] for s in states]
    torch._foreach_add_(steps, 1)
    beta1, beta2 = group["betas"]
    torch._fused_adam_(
        params,
        [p.grad for p in params],
        [s["exp_avg"] for s in states],
        [s["exp_avg_sq"] for s in states],
        [],
        steps,
        amsgrad=False,
        lr=group["lr"],
        beta1=beta1,
        beta2=beta2,
        weight_decay=group["weight_decay"],
        eps=group["eps"],
        maximize=False,
    )


def _distance_grad(diff: torch.Tensor, loss_function: str) -> torch.Tensor:
    """d dist(q, y) / dq for ``diff = q - y``."""
    if loss_function == "l2":
        return 2.0 * diff
    if loss_function == "l1":
        return torch.sign(diff)
    return diff.clamp(-1.0, 1.0)  # smooth_l1 with beta = 1


class TD3Updater:
    """Optimisers, delayed actor step, Polyak targets and PER priorities around a ``TD3Loss``.

    Args:
        loss_module: from :func:`make_td3_loss` (``reduction="none"``).
        lr_actor, lr_critic: Adam learning rates (paper: 1e-3).
        policy_delay: actor and target update every this many calls (TD3: 2).
        tau: Polyak factor of the target networks (TD3: 0.005).
        bc_weight, actor_l2, normalize_q: actor-loss extras (module docstring); defaults = TD3.
        fused: fused Adam kernels (about 3x faster on CPU than the default for-each Adam).
        fast: functional fast path (needs ``ActorNet``/``CriticNet`` from :mod:`rmpl.agent`);
            ``False`` runs ``TD3Loss.value_loss``/``actor_loss`` and ``SoftUpdate`` instead.
        priority_key, weight_key: where priorities are written and IS weights read.
        flush_denormal: run each update with flush-to-zero on (module docstring, "Subnormal
            floats"; about 7x faster Adam steps late in a run); the caller's setting is restored.
        matmul_precision: ``"ieee"`` (fp32, default) or ``"bf16"``: during the update, oneDNN
            rounds the inputs of fp32 matrix products to bfloat16 (fp32 accumulation and
            outputs, about 0.2 % relative error per product; parameters, gradients and Adam stay
            fp32). About 2.3x faster 500x500 products on CPUs with AMX/AVX512-BF16; opt-in, since
            it departs from the paper's fp32 numerics.
    """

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
        fast: bool = True,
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

        lm = loss_module
        self._actor_params = [
            p for p in lm.actor_network_params.values(True, True) if p.requires_grad
        ]
        self._critic_params = list(lm.qvalue_network_params.values(True, True))
        self.actor_optim = torch.optim.Adam(self._actor_params, lr=lr_actor, fused=fused)
        self.critic_optim = torch.optim.Adam(self._critic_params, lr=lr_critic, fused=fused)
        self._soft = SoftUpdate(lm, tau=self.tau) if (lm.delay_actor or lm.delay_qvalue) else None

        anet = lm.actor_network.module
        cnet = lm.qvalue_network.module
        a_act = _act_pair(getattr(anet, "act", None))
        c_act = _act_pair(getattr(cnet, "act", None))
        self.fast = (
            bool(fast)
            and isinstance(anet, ActorNet)
            and isinstance(cnet, CriticNet)
            and a_act is not None
            and c_act is not None
            and lm.loss_function in ("l2", "l1", "smooth_l1")
        )
        if not self.fast and lm.qvalue_network.in_keys[0] != lm.actor_network.in_keys[0]:
            # TD3Loss passes the critic only the actor's next-step keys
            raise ValueError(
                "an asymmetric critic (its own observation key) needs the fast path (fast=True)"
            )
        if fast and not self.fast:
            raise TypeError(
                "fast=True needs rmpl.agent.ActorNet / CriticNet with Tanh or ReLU hidden "
                "activations; pass fast=False for other networks"
            )
        # target params: the loss's own target copies, or the online ones without delay
        t_actor = lm.target_actor_network_params if lm.delay_actor else lm.actor_network_params
        t_critic = lm.target_qvalue_network_params if lm.delay_qvalue else lm.qvalue_network_params
        pairs: list[tuple[torch.Tensor, torch.Tensor]] = []
        for src, tgt, on in (
            (lm.actor_network_params, t_actor, lm.delay_actor),
            (lm.qvalue_network_params, t_critic, lm.delay_qvalue),
        ):
            if on:
                pairs += [(tgt.get(k), p) for k, p in src.items(True, True) if p.requires_grad]
        self._polyak_targets = [t for t, _ in pairs]
        self._polyak_sources = [s for _, s in pairs]
        if self.fast:
            amod, cmod = lm.actor_network, lm.qvalue_network
            self._a_act, self._a_dact = a_act
            self._c_act, self._c_dact = c_act
            self._actor_layers = _linear_params(lm.actor_network_params, amod)
            self._t_actor_layers = _linear_params(t_actor, amod)
            self._critic_layers = _linear_params(lm.qvalue_network_params, cmod)
            self._t_critic_layers = _linear_params(t_critic, cmod)
            # the actor term through Q_1 (detached views share storage with the parameters)
            self._q1_layers = [(w.detach()[0], b.detach()[0]) for w, b in self._critic_layers]
            n_in = self._q1_layers[0][0].shape[1]
            self._act_cols = slice(n_in - anet.loc.numel(), n_in)
            self._loc = anet.loc
            self._scale = anet.scale
            # what each network reads: an asymmetric critic reads another key than the actor
            self._actor_key = lm.actor_network.in_keys[0]
            self._critic_key = lm.qvalue_network.in_keys[0]
            owned = {id(p) for wb in self._actor_layers + self._critic_layers for p in wb}
            if any(id(p) not in owned for p in self._actor_params + self._critic_params):
                raise RuntimeError("fast path: every trained parameter must belong to a Linear")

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
        step = self._update_fast if self.fast else self._update_reference
        ftz = self.flush_denormal and not flush_denormal_enabled()
        if ftz:
            torch.set_flush_denormal(True)
        try:
            if self.matmul_precision == "ieee":
                out = step(batch, actor and delayed)
            else:
                flags = torch.backends.mkldnn.matmul
                prev = flags.fp32_precision
                flags.fp32_precision = self.matmul_precision
                try:
                    out = step(batch, actor and delayed)
                finally:
                    flags.fp32_precision = prev
            if delayed and not actor:
                with torch.no_grad():
                    if self.fast:
                        self._polyak()
                    elif self._soft is not None:
                        self._soft.step()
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

    def _polyak(self) -> None:
        if self._polyak_targets:
            torch._foreach_lerp_(self._polyak_targets, self._polyak_sources, self.tau)

    # ------------------------------------------------------------------ fast path
    @staticmethod
    def _grad_buffers(layers) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """The layers' ``.grad`` tensors, allocated once and written in place by every update."""
        bufs = []
        for w, b in layers:
            for p in (w, b):
                if p.grad is None or p.grad.shape != p.shape or not p.grad.is_contiguous():
                    p.grad = torch.zeros_like(p, memory_format=torch.contiguous_format)
            bufs.append((w.grad, b.grad))
        return bufs

    @torch.no_grad()
    def _update_fast(self, batch: TensorDictBase, actor_step: bool) -> dict[str, float]:
        lm = self.loss
        obs = batch.get(self._actor_key)
        act = batch.get("action")
        nxt = batch.get("next")
        obs_next = nxt.get(self._actor_key)
        cobs, cobs_next = obs, obs_next
        if self._critic_key != self._actor_key:
            cobs, cobs_next = batch.get(self._critic_key), nxt.get(self._critic_key)
        reward = nxt.get("reward").reshape(-1)
        term = nxt.get("terminated", None)
        term = (nxt.get("done") if term is None else term).reshape(-1)
        w = self._weights(batch)
        b = obs.shape[0]
        discount = (~term).to(reward.dtype)
        m = batch.get("steps_to_next_obs", None)  # n-step transitions: gamma^m (as TorchRL's TD0)
        if m is None:
            discount = discount * self.gamma
        else:
            discount = discount * torch.pow(self.gamma, m.reshape(-1).to(reward.dtype))
        # same draw, same order as TD3Loss.value_loss
        noise = (torch.randn_like(act) * lm.policy_noise).clamp_(-lm.noise_clip, lm.noise_clip)
        # ---- critic: y, per-sample loss, dL/dq, hand-written backward, Adam
        pre, _ = _mlp_forward(obs_next, self._t_actor_layers, self._a_act)
        a_next = torch.addcmul(self._loc, self._scale, torch.tanh(pre))
        a_next = torch.clamp(a_next + noise, lm.min_action, lm.max_action)
        x_next = torch.cat([cobs_next, a_next], -1)
        q_next, _ = _twin_forward(x_next, self._t_critic_layers, self._c_act)
        y = torch.addcmul(reward, discount, q_next.amin(0))
        x = torch.cat([cobs, act], -1)
        q, hs = _twin_forward(x, self._critic_layers, self._c_act)
        diff = q - y
        # L_Q = (1/B) sum_i w_i l_i and dL_Q/dq_ki = (w_i / B) dist'(q_ki - y_i)
        if lm.loss_function == "l2":
            per_sample = diff.square().sum(0)
            gq = diff * (2.0 / b if w is None else w * (2.0 / b))
        else:
            per_sample = _DISTANCE[lm.loss_function](q, y.expand_as(q), reduction="none").sum(0)
            gq = _distance_grad(diff, lm.loss_function) * (1.0 / b if w is None else w / b)
        loss_q = per_sample.mean() if w is None else torch.dot(per_sample, w) / b
        # the weight gradients go straight into the parameters' .grad tensors
        _twin_backward(
            x,
            self._critic_layers,
            hs,
            gq,
            self._c_dact,
            out=self._grad_buffers(self._critic_layers),
        )
        _adam_step(self.critic_optim)
        delta = diff.abs_().amax(0)
        batch.set(self.priority_key, delta)
        out = {"loss_qvalue": loss_q.item(), "td_error": delta.mean().item()}
        if actor_step:
            # ---- actor: L_pi through the just-updated Q_1, hand-written backward, Adam, Polyak
            pre, ahs = _mlp_forward(obs, self._actor_layers, self._a_act)
            t = torch.tanh(pre)
            a_pi = torch.addcmul(self._loc, self._scale, t)
            x_pi = torch.cat([cobs, a_pi], -1)
            q1, chs = _mlp_forward(x_pi, self._q1_layers, self._c_act)
            q1 = q1.squeeze(-1)
            loss_a, g_q1, g_a = self._actor_loss_and_grads(batch, a_pi, q1)
            _, g_x = _mlp_backward(
                x_pi, self._q1_layers, chs, g_q1.unsqueeze(-1), self._c_dact, False, self._act_cols
            )
            g_a = g_x if g_a is None else g_a + g_x
            g_pre = torch.ops.aten.tanh_backward(g_a * self._scale, t)
            bufs = self._grad_buffers(self._actor_layers)  # written in place, as above
            _mlp_backward(obs, self._actor_layers, ahs, g_pre, self._a_dact, out=bufs)
            _adam_step(self.actor_optim)
            self._polyak()
            out["loss_actor"] = float(loss_a)
            out["q_actor"] = q1.mean().item()
        return out

    def _actor_loss_and_grads(self, batch, a, q1):
        """Value of L_pi (module docstring), dL/dq1 (B,) and the direct dL/da (B, A) or None."""
        b, n_a = a.shape
        scale = self.q_weight
        if self.normalize_q:
            scale = scale / q1.abs().mean().clamp_min(1e-6)
        loss = -q1.mean() * scale
        g_q1 = torch.full_like(q1, -1.0 / b) * scale
        g_a = None
        if self.actor_l2 > 0:
            loss = loss + self.actor_l2 * a.pow(2).mean()
            g_a = a * (2.0 * self.actor_l2 / (b * n_a))
        if self.bc_weight > 0:
            m = batch.get("is_demo").reshape(-1).to(a.dtype)
            diff = a - batch.get("demo_action")
            denom = m.sum().clamp_min(1.0)
            loss = loss + self.bc_weight * (m * diff.pow(2).mean(-1)).sum() / denom
            g_bc = diff * (m * (2.0 * self.bc_weight / n_a) / denom).unsqueeze(-1)
            g_a = g_bc if g_a is None else g_a + g_bc
        return loss, g_q1, g_a

    # ------------------------------------------------------------------ reference path
    def _update_reference(self, batch: TensorDictBase, actor_step: bool) -> dict[str, float]:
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
            if self._soft is not None:
                self._soft.step()
            out["loss_actor"] = loss_a.item()
            out["q_actor"] = meta_a["state_action_value_actor"][0].mean().item()
        return out
