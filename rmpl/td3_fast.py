"""TD3's update (:mod:`rmpl.loss`'s equations) with the forward and backward of the MLPs written out.

``algo.update_path=fast`` (the default); ``algo.update_path=torchrl`` trains with :class:`rmpl.loss.TD3Updater`
on TorchRL's ``TD3Loss`` instead. The two compute the same losses, priorities and parameter
updates on the same parameter tensors, with the same random draws in the same order (the target
policy's noise): tests/test_td3_fast.py checks this one on ``TD3Loss``'s results, batch by batch.
It is here because it is faster: ``python -m rmpl.bench train`` times both in the same run
(``td3_update_ms`` against ``td3_update_torchrl_ms``; 6.9 against 11.7 ms per update, 1.68x, on
one contended core of the 2-core machine, the paper's sizes; ``td3_speedup_vs_torchrl`` must stay
at least 1.3 for this module to stay), the same role as ``td3_fast`` beside ``td3`` in TorchRL's
sota-implementations.

How: the twin critic runs as batched matrix products over a leading dimension of 2
(``torch.baddbmm``), the actor term through ``Q_1`` only, without an autograd graph; the weight
gradients are written in place into ``.grad`` buffers allocated once (``out=``), the twin's
shared input is broadcast, not copied; the fused Adam kernel runs without ``Optimizer.step``'s
bookkeeping, and Polyak averaging is one ``torch._foreach_lerp_``. The critic reads its own
input key (``in_keys[0]`` of the critic; ``"critic_observation"`` for an asymmetric critic,
:func:`rmpl.agent.make_critic`, which ``TD3Loss`` cannot feed), the actor its own. It needs
:class:`rmpl.agent.ActorNet` / :class:`rmpl.agent.CriticNet` with Tanh or ReLU hidden units and
an ``l2``, ``l1`` or ``smooth_l1`` critic loss.

The GEMMs of the 500-wide critic layers are most of the cost on CPU (about 2.5 of ~4.5 ms at batch
64 on an idle core); ``matmul_precision="bf16"`` (opt-in) runs them with bfloat16 inputs.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from torch import nn
from torchrl.objectives import TD3Loss

from rmpl.agent import ActorNet, CriticNet
from rmpl.loss import TD3Updater

__all__ = ["FastTD3Updater"]

_DISTANCE = {"l2": F.mse_loss, "l1": F.l1_loss, "smooth_l1": F.smooth_l1_loss}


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


# Forward and hand-written backward of the two MLPs (no autograd graph). Hidden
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


class FastTD3Updater(TD3Updater):
    """:class:`rmpl.loss.TD3Updater` with the update written out (module docstring); the same
    arguments, state and checkpoints. Raises ``TypeError`` for networks it cannot run."""

    path = "fast"

    def _check_networks(self, lm: TD3Loss) -> None:
        anet = lm.actor_network.module
        cnet = lm.qvalue_network.module
        a_act = _act_pair(getattr(anet, "act", None))
        c_act = _act_pair(getattr(cnet, "act", None))
        if not (
            isinstance(anet, ActorNet)
            and isinstance(cnet, CriticNet)
            and a_act is not None
            and c_act is not None
            and lm.loss_function in ("l2", "l1", "smooth_l1")
        ):
            raise TypeError(
                "the fast TD3 update needs rmpl.agent.ActorNet / CriticNet with Tanh or ReLU "
                "hidden activations and an l2, l1 or smooth_l1 loss; use "
                "rmpl.loss.TD3Updater (algo.update_path=torchrl) for other networks"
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
        trained = [p for p in lm.actor_network_params.values(True, True) if p.requires_grad]
        trained += list(lm.qvalue_network_params.values(True, True))
        owned = {id(p) for wb in self._actor_layers + self._critic_layers for p in wb}
        if any(id(p) not in owned for p in trained):
            raise RuntimeError("fast path: every trained parameter must belong to a Linear")

    def _update_targets(self) -> None:
        if self._polyak_targets:
            torch._foreach_lerp_(self._polyak_targets, self._polyak_sources, self.tau)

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
    def _step(self, batch: TensorDictBase, actor_step: bool) -> dict[str, float]:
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
            self._update_targets()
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
