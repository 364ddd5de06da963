"""Actor/critic/exploration builders and the TD3 update, checked against TD3 written out by hand.

The hand computations call the real TorchRL modules with the loss's parameters (``to_module``)
and take gradients with autograd; both updaters are checked against them: ``rmpl.loss.TD3Updater``
(TorchRL's ``TD3Loss``) and ``rmpl.td3_fast.FastTD3Updater`` (hand-written backward; checked
against ``TD3Loss`` itself in tests/test_td3_fast.py).
"""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ValueOperator

from rmpl.agent import make_actor, make_critic, make_exploration
from rmpl.loss import TD3Updater, make_td3_loss
from rmpl.memory import make_replay
from rmpl.td3_fast import FastTD3Updater

OBS, ACT, B = 5, 3, 12
GAMMA, SIGMA_P, CLIP = 0.9, 0.2, 0.5
OBS_SPEC = Unbounded(shape=(OBS,))
ACT_SPEC = Bounded(-1.0, 1.0, (ACT,))


def build(fast=True, seed=0, lr=1e-3, lr_critic=None, policy_delay=2, loss_function="l2", **kw):
    torch.manual_seed(seed)
    actor = make_actor(OBS_SPEC, ACT_SPEC, hidden=(16, 16))
    critic = make_critic(OBS_SPEC, ACT_SPEC, hidden=(24, 24))
    loss = make_td3_loss(actor, critic, ACT_SPEC, gamma=GAMMA, loss_function=loss_function)
    lr_c = lr if lr_critic is None else lr_critic
    cls = FastTD3Updater if fast else TD3Updater
    return cls(loss, lr, lr_c, policy_delay=policy_delay, **kw)


def batch(seed=1, weights=True, demos=False, n=B):
    g = torch.Generator().manual_seed(seed)
    td = TensorDict(
        {
            "observation": torch.randn(n, OBS, generator=g),
            "action": torch.rand(n, ACT, generator=g) * 2 - 1,
            "next": {
                "observation": torch.randn(n, OBS, generator=g),
                "reward": torch.randn(n, 1, generator=g),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.arange(n).reshape(n, 1) % 3 == 0,
            },
        },
        batch_size=[n],
    )
    if weights:
        td["priority_weight"] = torch.rand(n, generator=g) + 0.1
    if demos:
        td["is_demo"] = torch.arange(n) % 2 == 0
        td["demo_action"] = torch.rand(n, ACT, generator=g) * 2 - 1
    return td


def params_of(tdparams, k=None, grad=False):
    """Copy of a loss's params (optionally member k of a stack), as leaves if ``grad``."""
    out = TensorDict({}, [])
    leaves = {}
    for key, v in tdparams.items(True, True):
        leaf = v.detach().clone().requires_grad_(grad and v.requires_grad)
        leaves[key] = leaf
        out.set(key, leaf if k is None else leaf[k])
    return out, leaves


def run_module(module, params, **tensors):
    n = next(iter(tensors.values())).shape[0]
    with params.to_module(module):
        return module(TensorDict(tensors, batch_size=[n]))


def hand_critic_loss(up, td, noise, leaves_grad=False):
    """TD3 critic loss and |delta| by hand: y = r + g^m (1-d) min_k Q'_k(s', clip(pi'(s') + eps))."""
    lm = up.loss
    s, a = td["observation"], td["action"]
    s2, r = td["next", "observation"], td["next", "reward"].squeeze(-1)
    d = td["next", "terminated"].squeeze(-1).float()
    t_actor, _ = params_of(lm.target_actor_network_params)
    a2 = run_module(lm.actor_network, t_actor, observation=s2)["action"]
    a2 = (a2 + noise.clamp(-CLIP, CLIP)).clamp(-1.0, 1.0)
    q_next = []
    for k in range(2):
        p, _ = params_of(lm.target_qvalue_network_params, k)
        q_next.append(run_module(lm.qvalue_network, p, observation=s2, action=a2))
    q_next = torch.minimum(*[q["state_action_value"].squeeze(-1) for q in q_next])
    m = td.get("steps_to_next_obs", torch.ones(B, 1)).squeeze(-1).float()
    y = r + GAMMA**m * (1 - d) * q_next
    _, leaves = params_of(lm.qvalue_network_params, grad=leaves_grad)
    qs = []
    for k in range(2):
        p = TensorDict({}, [])
        for key, v in leaves.items():
            p.set(key, v[k])
        qs.append(run_module(lm.qvalue_network, p, observation=s, action=a)["state_action_value"])
    qs = torch.stack([q.squeeze(-1) for q in qs])
    per_sample = ((qs - y) ** 2).sum(0)
    delta = (qs - y).abs().amax(0)
    return per_sample, delta, leaves


# ----------------------------------------------------------------------------- builders


def test_actor_shapes_bounds_and_spec_driven_sizes():
    spec = Bounded(torch.tensor([0.0, -3.0]), torch.tensor([2.0, -1.0]), (2,))
    actor = make_actor(Composite(observation=Unbounded(shape=(9,))), spec, hidden=(7,))
    assert isinstance(actor, TensorDictModule)
    assert actor.in_keys == ["observation"] and actor.out_keys == ["action"]
    layers = actor.module.layers
    assert [tuple(m.weight.shape) for m in layers] == [(7, 9), (2, 7)]
    td = TensorDict(observation=torch.randn(50, 9) * 10, batch_size=[50])
    a = actor(td)["action"]
    assert a.shape == (50, 2) and spec.is_in(a)
    with torch.no_grad():  # zero output layer: pi = box centre; saturated: pi -> the bounds
        layers[-1].weight.zero_()
        layers[-1].bias.zero_()
        torch.testing.assert_close(actor(td)["action"], torch.tensor([1.0, -2.0]).expand(50, 2))
        layers[-1].bias.copy_(torch.tensor([30.0, -30.0]))
        torch.testing.assert_close(actor(td)["action"], torch.tensor([2.0, -3.0]).expand(50, 2))
    assert isinstance(actor.module.act, nn.Tanh)


def test_critic_shapes():
    critic = make_critic(OBS_SPEC, ACT_SPEC)
    assert isinstance(critic, ValueOperator)
    assert critic.in_keys == ["observation", "action"]
    assert critic.out_keys == ["state_action_value"]
    assert [tuple(m.weight.shape) for m in critic.module.layers] == [
        (500, OBS + ACT),
        (500, 500),
        (1, 500),
    ]
    td = TensorDict(observation=torch.randn(4, OBS), action=torch.rand(4, ACT), batch_size=[4])
    assert critic(td)["state_action_value"].shape == (4, 1)


def test_twin_critics_are_independent():
    lm = build().loss
    w = lm.qvalue_network_params["module", "layers", "0", "weight"]
    assert w.shape[0] == 2 and not torch.allclose(w[0], w[1])
    a = lm.actor_network_params["module", "layers", "0", "weight"]
    assert a is lm.actor_network.module.layers[0].weight  # the policy follows training


@pytest.mark.parametrize("fast", [True, False])
def test_critic_module_passed_in_reads_the_trained_q1(fast):
    torch.manual_seed(0)
    actor = make_actor(OBS_SPEC, ACT_SPEC, hidden=(16, 16))
    critic = make_critic(OBS_SPEC, ACT_SPEC, hidden=(24, 24))
    cls = FastTD3Updater if fast else TD3Updater
    up = cls(make_td3_loss(actor, critic, ACT_SPEC), lr_critic=1e-2)
    td = batch()
    q_before = critic(td.select("observation", "action").clone())["state_action_value"]
    for i in range(3):
        up.update(batch(seed=i))
    q = critic(td.select("observation", "action").clone())["state_action_value"]
    p0, _ = params_of(up.loss.qvalue_network_params, 0)
    expect = run_module(
        up.loss.qvalue_network, p0, observation=td["observation"], action=td["action"]
    )
    torch.testing.assert_close(q, expect["state_action_value"])
    assert not torch.allclose(q, q_before)


def test_gaussian_exploration_anneals_and_has_sigma():
    actor = make_actor(OBS_SPEC, Bounded(-10.0, 10.0, (ACT,)))
    with torch.no_grad():
        actor.module.layers[-1].weight.zero_()
        actor.module.layers[-1].bias.zero_()  # pi(s) = 0
    pol = make_exploration(actor, Bounded(-10.0, 10.0, (ACT,)), 0.5, 0.3, annealing_num_steps=100)
    td = TensorDict(observation=torch.randn(20_000, OBS), batch_size=[20_000])
    torch.manual_seed(0)
    std = pol(td.clone())["action"].std().item()
    assert std == pytest.approx(0.5, rel=0.03)
    pol.step(50)
    assert pol.sigma == pytest.approx(0.4)
    torch.testing.assert_close(pol.noise.sigma, torch.tensor(0.4))
    assert pol(td.clone())["action"].std().item() == pytest.approx(0.4, rel=0.03)
    pol.step(1000)
    assert pol.sigma == pytest.approx(0.3)
    # the closed-form step matches TorchRL's own per-frame loop
    ref = make_exploration(actor, ACT_SPEC, 0.5, 0.3, annealing_num_steps=100)
    for _ in range(37):
        ref.noise.step()
    mine = make_exploration(actor, ACT_SPEC, 0.5, 0.3, annealing_num_steps=100)
    mine.step(37)
    assert mine.sigma == pytest.approx(ref.sigma, abs=1e-6)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        assert pol(td.clone())["action"].abs().max().item() == 0.0


def test_exploration_is_clipped_to_the_action_box():
    pol = make_exploration(make_actor(OBS_SPEC, ACT_SPEC), ACT_SPEC, 0.5, 0.5)
    a = pol(TensorDict(observation=torch.randn(5000, OBS) * 5, batch_size=[5000]))["action"]
    assert ACT_SPEC.is_in(a) and a.abs().max().item() == 1.0


def test_ou_exploration_variance():
    """OU with unit stationary std: Var[x_t] = 1 - (1 - theta dt)^(2t) from x_0 = 0."""
    theta, dt, n, steps, eps = 0.15, 0.05, 4000, 60, 0.3
    box = Bounded(-100.0, 100.0, (ACT,))
    actor = make_actor(OBS_SPEC, box)
    pol = make_exploration(actor, box, eps, eps, noise="ou", ou_theta=theta, ou_dt=dt)
    td = TensorDict(
        observation=torch.randn(n, OBS), is_init=torch.ones(n, 1, dtype=torch.bool), batch_size=[n]
    )
    torch.manual_seed(0)
    for _ in range(steps):
        td = pol(td)
        td["is_init"] = torch.zeros(n, 1, dtype=torch.bool)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        clean = actor(td.clone())["action"]
    x = (td["action"] - clean) / eps
    expect = 1 - (1 - theta * dt) ** (2 * steps)
    assert x.var().item() == pytest.approx(expect, rel=0.05)
    with pytest.raises(ValueError):
        make_exploration(actor, box, noise="pink")


# ----------------------------------------------------------------------------- TD3 update


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("weights", [True, False])
@pytest.mark.parametrize("nstep", [False, True])
def test_critic_target_loss_and_priority_by_hand(fast, weights, nstep):
    up = build(fast=fast)
    td = batch(weights=weights)
    if nstep:  # n-step transitions (rmpl.train.NStep): discount gamma^m
        td["steps_to_next_obs"] = (torch.arange(B) % 3 + 1).reshape(B, 1)
    torch.manual_seed(5)
    noise = torch.randn(B, ACT) * SIGMA_P  # the update draws exactly this first
    per_sample, delta, _ = hand_critic_loss(up, td, noise)
    w = td["priority_weight"] if weights else torch.ones(B)
    torch.manual_seed(5)
    out = up.update(td)
    assert out["loss_qvalue"] == pytest.approx((w * per_sample).mean().item(), rel=1e-5)
    torch.testing.assert_close(td["td_error"], delta, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("fast", [True, False])
def test_importance_weights_enter_the_critic_gradient(fast):
    """grad of (1/B) sum_i w_i l_i; with w = B e_j it is the gradient of l_j alone."""
    td = batch()
    for w in (td["priority_weight"], B * torch.nn.functional.one_hot(torch.tensor(4), B).float()):
        up = build(fast=fast, lr_critic=0.0)
        td["priority_weight"] = w
        torch.manual_seed(5)
        noise = torch.randn(B, ACT) * SIGMA_P
        per_sample, _, leaves = hand_critic_loss(up, td, noise, leaves_grad=True)
        (w * per_sample).mean().backward()
        torch.manual_seed(5)
        up.update(td.clone())
        for key, p in up.loss.qvalue_network_params.items(True, True):
            torch.testing.assert_close(p.grad, leaves[key].grad, rtol=1e-4, atol=1e-6)
    # and the two weightings give different gradients
    assert not torch.allclose(p.grad, torch.zeros_like(p.grad))


@pytest.mark.parametrize(
    "fast, asymmetric", [(True, False), (False, False), (True, True)]
)  # an asymmetric critic needs the fast path
@pytest.mark.parametrize("extras", [False, True])
def test_actor_loss_and_gradient_by_hand(fast, asymmetric, extras):
    """L_pi through Q_1(c, pi(s)): the actor reads s; the critic c = s, or its own key
    (``critic_observation``) when asymmetric (module docstring of rmpl.loss)."""
    kw = dict(bc_weight=1.0, actor_l2=0.1, normalize_q=True) if extras else {}
    if asymmetric:
        up, td = _asymmetric(extras=extras, lr=0.0, policy_delay=1)
    else:
        up, td = build(fast=fast, lr=0.0, policy_delay=1, **kw), batch(demos=True)
    ckey = up.loss.qvalue_network.in_keys[0]
    lm = up.loss
    actor_p, a_leaves = params_of(lm.actor_network_params, grad=True)
    a = run_module(lm.actor_network, actor_p, observation=td["observation"])["action"]
    q1_p, _ = params_of(lm.qvalue_network_params, 0)
    q1 = run_module(lm.qvalue_network, q1_p, **{ckey: td[ckey]}, action=a)
    q1 = q1["state_action_value"].squeeze(-1)
    if extras:
        m = td["is_demo"].float()
        bc = (m * ((a - td["demo_action"]) ** 2).mean(-1)).sum() / m.sum()
        loss = -q1.mean() / q1.detach().abs().mean() + 0.1 * (a**2).mean() + bc
    else:
        loss = -q1.mean()
    loss.backward()
    out = up.update(td)
    assert out["loss_actor"] == pytest.approx(loss.item(), rel=1e-5)
    for key, p in lm.actor_network_params.items(True, True):
        if p.requires_grad:
            torch.testing.assert_close(p.grad, a_leaves[key].grad, rtol=1e-4, atol=1e-7)


def _snapshot(tdparams):
    return tdparams.detach().clone()


def _changed(before, now):
    return any(not torch.equal(before[k], now[k]) for k in before.keys(True, True))


@pytest.mark.parametrize("fast", [True, False])
def test_actor_and_targets_update_every_policy_delay(fast):
    up = build(fast=fast, lr=1e-2, policy_delay=3)
    lm = up.loss
    for call in range(1, 8):
        a0 = _snapshot(lm.actor_network_params)
        c0 = _snapshot(lm.qvalue_network_params)
        ta0 = _snapshot(lm.target_actor_network_params)
        tc0 = _snapshot(lm.target_qvalue_network_params)
        out = up.update(batch(seed=call))
        step = call % 3 == 0
        assert _changed(c0, lm.qvalue_network_params)
        assert _changed(a0, lm.actor_network_params) == step
        assert _changed(ta0, lm.target_actor_network_params) == step
        assert _changed(tc0, lm.target_qvalue_network_params) == step
        assert ("loss_actor" in out) == step
        if step:  # Polyak: theta' <- tau theta + (1 - tau) theta'
            for src, before, now in (
                (lm.actor_network_params, ta0, lm.target_actor_network_params),
                (lm.qvalue_network_params, tc0, lm.target_qvalue_network_params),
            ):
                for k, p in src.items(True, True):
                    if p.requires_grad:
                        expect = 0.005 * p.detach() + 0.995 * before[k]
                        torch.testing.assert_close(now[k], expect, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("fast", [True, False])
def test_q_weight_zero_leaves_only_the_bc_gradient(fast):
    """w_Q = 0: the actor step is pure behaviour cloning, so it moves pi towards a^demo."""
    up = build(fast=fast, lr=1e-2, policy_delay=1, bc_weight=1.0, normalize_q=True)
    up.q_weight = 0.0
    b = batch(seed=3, demos=True)
    lm = up.loss
    with torch.no_grad(), lm.actor_network_params.to_module(lm.actor_network):
        before = lm.actor_network(b.select("observation").clone())["action"]
    out = up.update(b.clone())
    with torch.no_grad(), lm.actor_network_params.to_module(lm.actor_network):
        after = lm.actor_network(b.select("observation").clone())["action"]
    m = b["is_demo"].reshape(-1)
    err = lambda a: (a - b["demo_action"])[m].pow(2).mean().item()  # noqa: E731
    assert err(after) < err(before)
    bc = (before - b["demo_action"]).pow(2).mean(-1)[m].mean().item()
    assert abs(out["loss_actor"] - bc) < 1e-5  # no -Q term in the loss value


@pytest.mark.parametrize("fast", [True, False])
def test_critic_warmup_freezes_the_actor_but_not_the_targets(fast):
    up = build(fast=fast, lr=1e-2, policy_delay=2)
    lm = up.loss
    a0 = _snapshot(lm.actor_network_params)
    for call in range(1, 5):
        c0 = _snapshot(lm.qvalue_network_params)
        tc0 = _snapshot(lm.target_qvalue_network_params)
        out = up.update(batch(seed=call), actor=False)
        assert _changed(c0, lm.qvalue_network_params)
        assert _changed(tc0, lm.target_qvalue_network_params) == (call % 2 == 0)
        assert "loss_actor" not in out
    assert not _changed(a0, lm.actor_network_params)


def _training_run(fast, seed=3, steps=12):
    torch.manual_seed(seed)
    rb = make_replay(capacity=200, batch_size=16, seed=seed)
    rb.extend(batch(seed=seed, weights=False, n=100))
    up = build(fast=fast, seed=seed)
    for _ in range(steps):
        up.train_step(rb)
    return up.loss.state_dict()


@pytest.mark.parametrize("fast", [True, False])
def test_same_seed_same_parameters(fast):
    a, b = _training_run(fast), _training_run(fast)
    assert all(torch.equal(a[k], b[k]) for k in a)
    c = _training_run(fast, seed=4)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_critic_fits_rewards():
    """gamma = 0: Q(s, a) -> r on a fixed batch; the weighted TD loss falls by 10x."""
    torch.manual_seed(0)
    actor = make_actor(OBS_SPEC, ACT_SPEC, hidden=(16, 16))
    critic = make_critic(OBS_SPEC, ACT_SPEC, hidden=(64, 64))
    up = FastTD3Updater(make_td3_loss(actor, critic, ACT_SPEC, gamma=0.0))
    td = batch(seed=2, n=32)
    td["next", "reward"] = td["observation"][:, :1] * td["action"][:, :1]
    first = up.update(td.clone())["loss_qvalue"]
    for _ in range(300):
        last = up.update(td.clone())["loss_qvalue"]
    assert last < first / 10


def test_updater_state_round_trip():
    up = build()
    for i in range(3):
        up.update(batch(seed=i))
    state = up.state_dict()
    other = build(seed=9)
    other.load_state_dict(state)
    assert other.num_updates == 3
    torch.manual_seed(0)
    o1 = up.update(batch(seed=7))
    torch.manual_seed(0)
    o2 = other.update(batch(seed=7))
    assert o1 == pytest.approx(o2)


def test_bf16_matmuls_stay_close_to_fp32():
    outs = []
    before = torch.backends.mkldnn.matmul.fp32_precision
    for precision in ("ieee", "bf16"):
        up = build(matmul_precision=precision, policy_delay=1)
        torch.manual_seed(0)
        outs.append(up.update(batch(n=64)))
        assert torch.backends.mkldnn.matmul.fp32_precision == before  # restored
    for k in outs[0]:
        assert outs[1][k] == pytest.approx(outs[0][k], rel=2e-2, abs=1e-3)
    with pytest.raises(ValueError):
        build(matmul_precision="fp16")


def test_bench_helpers():
    from rmpl.bench.train import projected_sweep_minutes, time_updates

    # 10 runs x 100k steps x 5 ms on 2 cores = 2.5e6 ms = 41.67 min
    assert projected_sweep_minutes(1.0, 4.0) == pytest.approx(41.6667, rel=1e-4)
    assert projected_sweep_minutes(1.0, 4.0, runs=20, cores=4) == pytest.approx(41.6667, rel=1e-4)
    rb = make_replay(capacity=100, batch_size=16, seed=0)
    rb.extend(batch(n=50, weights=False))
    up = build()
    wall, cpu = time_updates(up, rb, blocks=3, warmup=1)
    assert wall > 0 and cpu > 0
    assert up.num_updates == 2 * (3 + 1)  # blocks of policy_delay updates


def test_update_flops_match_torch_flop_counter():
    """The bench's analytic FLOP count of a fast update equals what torch's FlopCounterMode counts
    in the products the fast path actually runs (critic-only and actor steps, averaged)."""
    from torch.utils.flop_counter import FlopCounterMode

    from rmpl.bench.train import update_flops

    for kw in ({}, dict(bc_weight=1.0, actor_l2=0.1)):
        up = build(**kw)
        td = batch(n=64, demos=bool(kw))
        counts = []
        for actor_step in (False, True):
            with FlopCounterMode(display=False) as fc:
                up._step(td.clone(), actor_step)
            counts.append(fc.get_total_flops())
        assert counts[1] > counts[0] > 0
        expected = counts[0] + (counts[1] - counts[0]) / up.policy_delay
        assert update_flops(up, batch=64) == pytest.approx(expected, rel=1e-9)


def _asymmetric(extras=False, lr=1e-3, policy_delay=2):
    torch.manual_seed(0)
    spec = Composite(observation=OBS_SPEC, critic_observation=Unbounded(shape=(7,)))
    actor = make_actor(OBS_SPEC, ACT_SPEC, hidden=(16, 16))
    critic = make_critic(spec, ACT_SPEC, hidden=(24, 24), obs_key="critic_observation")
    assert critic.in_keys == ["critic_observation", "action"]
    loss = make_td3_loss(actor, critic, ACT_SPEC, gamma=GAMMA)
    kw = dict(bc_weight=1.0, actor_l2=0.1, normalize_q=True) if extras else {}
    up = FastTD3Updater(loss, lr, lr, policy_delay=policy_delay, **kw)
    td = batch(demos=True)
    g = torch.Generator().manual_seed(100)
    td["critic_observation"] = torch.randn(B, 7, generator=g)
    td["next", "critic_observation"] = torch.randn(B, 7, generator=g)
    return up, td


def test_asymmetric_critic_loss_and_priority_by_hand():
    """An asymmetric critic (``obs_key="critic_observation"``, 7 features against the actor's 5):
    y = r + g^m (1-d) min_k Q'_k(c', clip(pi'(s') + eps)) and l = sum_k (Q_k(c, a) - y)^2, with c
    the critic's observation and s the actor's."""
    up, td = _asymmetric()
    lm = up.loss
    torch.manual_seed(5)
    noise = torch.randn(B, ACT) * SIGMA_P
    t_actor, _ = params_of(lm.target_actor_network_params)
    a2 = run_module(lm.actor_network, t_actor, observation=td["next", "observation"])["action"]
    a2 = (a2 + noise.clamp(-CLIP, CLIP)).clamp(-1.0, 1.0)
    c2, c = td["next", "critic_observation"], td["critic_observation"]
    q_next, q = [], []
    for k in range(2):
        pt, _ = params_of(lm.target_qvalue_network_params, k)
        q_next.append(run_module(lm.qvalue_network, pt, critic_observation=c2, action=a2))
        p, _ = params_of(lm.qvalue_network_params, k)
        q.append(run_module(lm.qvalue_network, p, critic_observation=c, action=td["action"]))
    q_next = torch.minimum(*[v["state_action_value"].squeeze(-1) for v in q_next])
    d = td["next", "terminated"].squeeze(-1).float()
    y = td["next", "reward"].squeeze(-1) + GAMMA * (1 - d) * q_next
    qs = torch.stack([v["state_action_value"].squeeze(-1) for v in q])
    per_sample = ((qs - y) ** 2).sum(0)
    torch.manual_seed(5)
    out = up.update(td)
    w = td["priority_weight"]
    assert out["loss_qvalue"] == pytest.approx((w * per_sample).mean().item(), rel=1e-5)
    torch.testing.assert_close(td["td_error"], (qs - y).abs().amax(0), rtol=1e-5, atol=1e-6)
    # the actor's observation changes nothing in the critic's target but through pi'(s')
    up2, td2 = _asymmetric()
    td2["observation"] = torch.randn(B, OBS)
    torch.manual_seed(5)
    assert up2.update(td2)["loss_qvalue"] == pytest.approx(out["loss_qvalue"], rel=1e-6)


def test_asymmetric_critic_needs_the_fast_path():
    torch.manual_seed(0)
    spec = Composite(observation=OBS_SPEC, critic_observation=Unbounded(shape=(7,)))
    actor = make_actor(OBS_SPEC, ACT_SPEC, hidden=(16, 16))
    critic = make_critic(spec, ACT_SPEC, hidden=(24, 24), obs_key="critic_observation")
    loss = make_td3_loss(actor, critic, ACT_SPEC, gamma=GAMMA)
    with pytest.raises(ValueError, match="asymmetric"):
        TD3Updater(loss)


@pytest.mark.parametrize("fast", [True, False])
def test_updates_flush_subnormal_adam_moments_and_restore_the_mode(fast):
    """A dead unit's Adam first moment decays as m <- 0.9 m into subnormal floats; updates run
    with flush-to-zero (the subnormal is read and written as 0) and leave the caller's mode as
    it was. Without it the subnormal survives the step, scaled by beta_1."""
    from rmpl.loss import flush_denormal_enabled

    tiny = torch.finfo(torch.float32).tiny
    kept = []
    for flush in (True, False):
        up = build(fast=fast, policy_delay=1, flush_denormal=flush)
        up.update(batch())  # initialises Adam's state
        p = up._critic_params[0]
        m = up.critic_optim.state[p]["exp_avg"]
        m.view(-1)[0] = tiny / 4  # subnormal
        # a zero gradient for that entry: its input column is always 0 (as an empty slot is)
        td = batch(seed=2)
        td["observation"][:, 0] = 0.0
        td["next", "observation"][:, 0] = 0.0
        assert m.shape[-1] == OBS + ACT  # (K, out, in): entry (0, 0, 0) reads column 0
        assert not flush_denormal_enabled()
        up.update(td)
        assert not flush_denormal_enabled()  # restored
        kept.append(float(m.view(-1)[0]))
    assert kept[0] == 0.0
    assert kept[1] == pytest.approx(0.9 * tiny / 4, rel=1e-2)
    torch.set_flush_denormal(True)
    try:
        build(fast=fast).update(batch())
        assert flush_denormal_enabled()  # a caller's own flush mode is left on
    finally:
        torch.set_flush_denormal(False)


def test_flush_to_zero_leaves_a_fresh_run_unchanged():
    """On fresh networks nothing is subnormal yet: flush on or off, the same parameters."""
    runs = []
    for flush in (True, False):
        torch.manual_seed(3)
        rb = make_replay(capacity=200, batch_size=16, seed=3)
        rb.extend(batch(seed=3, weights=False, n=100))
        up = build(seed=3, flush_denormal=flush)
        for _ in range(12):
            up.train_step(rb)
        runs.append(up.loss.state_dict())
    assert all(torch.equal(runs[0][k], runs[1][k]) for k in runs[0])


def test_bench_subnormal_fraction():
    from rmpl.bench.train import subnormal_fraction

    up = build()
    up.update(batch())
    assert subnormal_fraction(up) == 0.0
    p = up._critic_params[0]
    m = up.critic_optim.state[p]["exp_avg"]
    m.view(-1)[:3] = torch.finfo(torch.float32).tiny / 8
    n = sum(up.critic_optim.state[q]["exp_avg"].numel() for q in up._critic_params)
    assert subnormal_fraction(up) == pytest.approx(3 / n)
