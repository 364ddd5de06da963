"""``rmpl.td3_fast`` against TorchRL's ``TD3Loss`` (``rmpl.loss.TD3Updater``) on the same batches.

The fast path may only stay beside the TorchRL one because it is faster (``python -m rmpl.bench
train``, ``td3_speedup_vs_torchrl``) and gives the same result: here, the losses, priorities,
gradients and the parameters (online and target) after each update, to float32 tolerance.
"""

import pytest
import torch
from test_agent import ACT_SPEC, OBS_SPEC, B, batch, build
from torch import nn

from rmpl.agent import make_actor, make_critic
from rmpl.loss import TD3Updater, make_td3_loss
from rmpl.td3_fast import FastTD3Updater


def _pair(**kw):
    """A TorchRL updater and a fast one on identical networks (same seed)."""
    ref, fast = build(fast=False, **kw), build(fast=True, **kw)
    assert (ref.path, fast.path) == ("torchrl", "fast")
    assert type(ref) is TD3Updater and isinstance(fast, FastTD3Updater)
    return ref, fast


def _close_params(a: TD3Updater, b: TD3Updater, rtol=1e-4, atol=2e-5):
    s1, s2 = a.loss.state_dict(), b.loss.state_dict()
    assert s1.keys() == s2.keys()
    for k in s1:  # actor, both critics and the three target networks
        torch.testing.assert_close(s2[k], s1[k], rtol=rtol, atol=atol)


@pytest.mark.parametrize("weights", [True, False])
def test_one_update_on_the_same_batch_gives_td3losss_losses_gradients_and_parameters(weights):
    """policy_delay = 1: the first call is a critic and an actor step and a Polyak update."""
    ref, fast = _pair(lr=1e-2, policy_delay=1)
    td = batch(seed=3, weights=weights)
    td["steps_to_next_obs"] = (torch.arange(B) % 3 + 1).reshape(B, 1)
    _close_params(ref, fast, rtol=0, atol=0)  # the same start
    outs = []
    for up in (ref, fast):
        b = td.clone()
        torch.manual_seed(7)  # the target policy's noise: both draw it first
        outs.append((up.update(b), b["td_error"]))
    (o1, d1), (o2, d2) = outs
    assert set(o1) == set(o2) == {"loss_qvalue", "td_error", "loss_actor", "q_actor"}
    for k in o1:
        assert o2[k] == pytest.approx(o1[k], rel=1e-5, abs=1e-7), k
    torch.testing.assert_close(d2, d1, rtol=1e-5, atol=1e-6)
    for get in (lambda u: u.loss.qvalue_network_params, lambda u: u.loss.actor_network_params):
        g1 = {k: p.grad for k, p in get(ref).items(True, True) if p.requires_grad}
        g2 = {k: p.grad for k, p in get(fast).items(True, True) if p.requires_grad}
        assert g1.keys() == g2.keys() and g1
        for k in g1:
            torch.testing.assert_close(g2[k], g1[k], rtol=1e-4, atol=1e-6)
    _close_params(ref, fast, rtol=1e-5, atol=1e-6)
    assert ref.num_updates == fast.num_updates == 1


@pytest.mark.parametrize(
    "extras, loss_function", [(False, "l2"), (True, "l2"), (False, "smooth_l1"), (True, "l1")]
)
def test_fast_path_matches_td3loss_over_several_updates(extras, loss_function):
    """Six updates (critic-only and delayed actor steps), the TD3+BC extras and the other
    distances: the same outputs, priorities and parameters after every one."""
    kw = dict(bc_weight=1.0, actor_l2=0.1, normalize_q=True) if extras else {}
    ref, fast = _pair(lr=1e-3, loss_function=loss_function, **kw)
    for i in range(6):
        outs = []
        for up in (ref, fast):
            td = batch(seed=10 + i, demos=True)
            td["steps_to_next_obs"] = (torch.arange(B) % 3 + 1).reshape(B, 1)
            torch.manual_seed(42 + i)
            outs.append((up.update(td), td["td_error"]))
        (o1, d1), (o2, d2) = outs
        assert o1.keys() == o2.keys() and ("loss_actor" in o1) == (i % 2 == 1)
        for k in o1:
            assert o2[k] == pytest.approx(o1[k], rel=1e-4, abs=1e-6)
        torch.testing.assert_close(d2, d1, rtol=1e-4, atol=1e-6)
        _close_params(ref, fast)


def test_critic_warmup_matches_td3loss():
    ref, fast = _pair(lr=1e-2, policy_delay=2)
    for i in range(4):
        for up in (ref, fast):
            torch.manual_seed(i)
            up.update(batch(seed=i), actor=False)
    _close_params(ref, fast)


def test_the_two_updaters_share_one_state_layout():
    """A checkpoint of either loads into the other (algo.update_path may change on resume)."""
    ref, fast = _pair()
    for i in range(3):
        fast.update(batch(seed=i))
    other = build(fast=False, seed=9)
    other.load_state_dict(fast.state_dict())
    assert other.num_updates == 3
    _close_params(fast, other, rtol=0, atol=0)
    torch.manual_seed(0)
    o1 = fast.update(batch(seed=7))
    torch.manual_seed(0)
    o2 = other.update(batch(seed=7))
    assert o1 == pytest.approx(o2, rel=1e-4)


def test_fast_path_needs_known_networks():
    torch.manual_seed(0)
    actor = make_actor(OBS_SPEC, ACT_SPEC, activation=nn.ELU)
    loss = make_td3_loss(actor, make_critic(OBS_SPEC, ACT_SPEC), ACT_SPEC)
    with pytest.raises(TypeError, match="algo.update_path=torchrl"):
        FastTD3Updater(loss)
    up = TD3Updater(loss)
    assert "loss_qvalue" in up.update(batch())
