"""Replay memory: PER sampling follows priorities, IS weights, priorities written by TD3, state I/O."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, LazyMemmapStorage, TensorDictPrioritizedReplayBuffer, Unbounded
from torchrl.data.replay_buffers.samplers import RandomSampler

from rmpl.agent import make_actor, make_critic
from rmpl.loss import TD3Updater, make_td3_loss
from rmpl.memory import (
    anneal_beta,
    get_beta,
    make_replay,
    sample_batch,
    set_beta,
    write_priorities,
)
from rmpl.td3_fast import FastTD3Updater

OBS, ACT = 6, 2


def transitions(n: int, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": torch.randn(n, OBS, generator=g),
            "action": torch.rand(n, ACT, generator=g) * 2 - 1,
            "next": {
                "observation": torch.randn(n, OBS, generator=g),
                "reward": torch.randn(n, 1, generator=g),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        batch_size=[n],
    )


def tree_priorities(rb, n: int) -> torch.Tensor:
    """The sampler's stored (p + eps)^alpha for the first n slots (TorchRL's sum tree)."""
    return torch.as_tensor(rb.sampler._sum_tree[torch.arange(n)])


def test_builders():
    rb = make_replay(capacity=50, batch_size=8)
    assert isinstance(rb, TensorDictPrioritizedReplayBuffer)
    assert rb.priority_key == "td_error"
    assert get_beta(rb) == pytest.approx(0.4) and rb.sampler.alpha == pytest.approx(0.6)
    uni = make_replay(capacity=50, prioritized=False, batch_size=8)
    assert isinstance(uni.sampler, RandomSampler) and get_beta(uni) is None
    rb.extend(transitions(20))
    s = rb.sample()
    assert s.batch_size == torch.Size([8])
    assert {"index", "priority_weight", "observation"} <= set(s.keys())
    uni.extend(transitions(20))
    assert uni.sample().batch_size == torch.Size([8])


def test_capacity_is_fifo():
    rb = make_replay(capacity=10, batch_size=4)
    rb.extend(transitions(25))
    assert len(rb) == 10
    stored = rb.storage[torch.arange(10)]["observation"]
    last = transitions(25)["observation"][15:]
    # the 10 newest transitions, in ring order
    assert {tuple(r.tolist()) for r in stored} == {tuple(r.tolist()) for r in last}


def test_memmap_storage_in_scratch_dir(tmp_path):
    rb = make_replay(capacity=30, batch_size=4, scratch_dir=tmp_path / "rb")
    assert isinstance(rb.storage, LazyMemmapStorage)
    rb.extend(transitions(12))
    assert any((tmp_path / "rb").rglob("*.memmap"))
    assert rb.sample().batch_size == torch.Size([4])


@pytest.mark.parametrize("alpha", [1.0, 0.6])
def test_sampling_follows_priorities(alpha):
    """One transition with a huge |delta| is drawn with P = p^a / sum p^a."""
    n, big, small = 100, 100.0, 0.01
    rb = make_replay(capacity=n, alpha=alpha, beta=0.4, batch_size=4000, seed=0)
    rb.extend(transitions(n))
    prio = torch.full((n,), small)
    prio[37] = big
    rb.update_priority(torch.arange(n), prio)
    idx = rb.sample()["index"]
    eps = rb.sampler._eps
    p = (prio + eps) ** alpha
    expect = (p[37] / p.sum()).item()
    freq = (idx == 37).double().mean().item()
    sd = (expect * (1 - expect) / idx.numel()) ** 0.5
    assert abs(freq - expect) < 4 * sd + 1e-3
    assert freq > 0.5  # far more than the uniform 1 %


def test_importance_weights_formula():
    """w_i = (N P(i))^-beta / max_j (N P(j))^-beta = (p_i^a / min_j p_j^a)^-beta."""
    n, alpha, beta = 10, 0.6, 0.5
    rb = make_replay(capacity=n, alpha=alpha, beta=beta, batch_size=500)
    rb.extend(transitions(n))
    prio = torch.linspace(0.1, 2.0, n)
    rb.update_priority(torch.arange(n), prio)
    s = rb.sample()
    p = (prio.double() + rb.sampler._eps) ** alpha
    prob = p / p.sum()
    w = (n * prob) ** -beta
    w = w / w.max()
    torch.testing.assert_close(s["priority_weight"].double(), w[s["index"]], rtol=1e-5, atol=1e-6)
    # annealing beta to 1 changes the weights to the full correction
    assert anneal_beta(rb, 10, 10) == pytest.approx(1.0)
    s = rb.sample()
    w1 = (n * prob) ** -1.0
    torch.testing.assert_close(
        s["priority_weight"].double(), (w1 / w1.max())[s["index"]], rtol=1e-5, atol=1e-6
    )
    assert anneal_beta(rb, 5, 10, beta0=0.4) == pytest.approx(0.7)
    set_beta(rb, 0.25)
    assert get_beta(rb) == pytest.approx(0.25)


def test_new_transitions_enter_at_max_priority():
    rb = make_replay(capacity=20, alpha=1.0, batch_size=4)
    rb.extend(transitions(5))
    rb.update_priority(torch.arange(5), torch.tensor([0.1, 3.0, 0.2, 0.3, 0.4]))
    rb.extend(transitions(2, seed=1))
    tree = tree_priorities(rb, 7)
    torch.testing.assert_close(tree[5:], torch.full((2,), 3.0 + rb.sampler._eps))


def _updater(seed=0, fast=True):
    torch.manual_seed(seed)
    obs, act = Unbounded(shape=(OBS,)), Bounded(-1.0, 1.0, (ACT,))
    loss = make_td3_loss(
        make_actor(obs, act, hidden=(16, 16)), make_critic(obs, act, hidden=(32, 32)), act
    )
    return (FastTD3Updater if fast else TD3Updater)(loss)


@pytest.mark.parametrize("fast", [True, False])
def test_td3_writes_abs_td_error_as_priority(fast):
    torch.manual_seed(0)
    rb = make_replay(capacity=64, alpha=0.6, batch_size=16, seed=1)
    rb.extend(transitions(64))
    before = tree_priorities(rb, 64).clone()
    up = _updater(fast=fast)
    assert up.path == ("fast" if fast else "torchrl")
    batch = rb.sample()
    up.update(batch)
    rb.update_tensordict_priority(batch)
    after = tree_priorities(rb, 64)
    idx = batch["index"]
    delta = batch["td_error"]
    assert delta.shape == (16,) and bool((delta >= 0).all())
    # the last write wins for an index drawn twice
    last = {int(i): float(d) for i, d in zip(idx, delta)}
    for i, d in last.items():
        assert after[i].item() == pytest.approx((d + rb.sampler._eps) ** 0.6, rel=1e-5)
    untouched = torch.ones(64, dtype=torch.bool)
    untouched[idx] = False
    torch.testing.assert_close(after[untouched], before[untouched])
    assert not torch.allclose(after[idx], before[idx])


def test_train_step_updates_priorities_and_sampling_follows():
    """After TD3 updates, sampled frequencies follow the new (|delta| + eps)^alpha."""
    torch.manual_seed(0)
    n = 32
    rb = make_replay(capacity=n, alpha=1.0, batch_size=n, seed=0)
    data = transitions(n)
    data["next", "reward"][5] = 50.0  # one transition the critic cannot fit yet
    rb.extend(data)
    up = _updater()
    for _ in range(4):
        up.train_step(rb)
    p = tree_priorities(rb, n).double()
    assert int(p.argmax()) == 5
    idx = rb.sample(20_000)["index"]
    freq = torch.bincount(idx, minlength=n).double() / idx.numel()
    torch.testing.assert_close(freq, p / p.sum(), atol=0.012, rtol=0.0)


@pytest.mark.parametrize("how", ["state_dict", "dumps"])
def test_state_round_trip_keeps_priorities(tmp_path, how):
    n = 40
    rb = make_replay(capacity=100, alpha=0.7, beta=0.5, batch_size=8, seed=5)
    rb.extend(transitions(n))
    rb.sample()  # advance the sampling RNG: its state is part of the buffer state
    rb.update_priority(torch.arange(n), torch.rand(n, generator=torch.Generator().manual_seed(3)))
    set_beta(rb, 0.8)
    rb2 = make_replay(capacity=100, alpha=0.7, beta=0.4, batch_size=8)
    if how == "state_dict":
        rb2.load_state_dict(rb.state_dict())
    else:
        rb.dumps(tmp_path / "rb")
        rb2.loads(tmp_path / "rb")
    assert len(rb2) == n
    torch.testing.assert_close(tree_priorities(rb2, 100), tree_priorities(rb, 100))
    assert get_beta(rb2) == pytest.approx(0.8)
    assert rb2.sampler._max_priority[0] == pytest.approx(float(rb.sampler._max_priority[0]))
    a = rb.storage[torch.arange(n)]
    b = rb2.storage[torch.arange(n)]
    assert (a == b).all()
    s1 = rb.sample()  # rb2 restored rb's sampling RNG
    s2 = rb2.sample()
    assert torch.equal(s1["index"], s2["index"])
    torch.testing.assert_close(s1["priority_weight"], s2["priority_weight"])
    # writing continues where it stopped
    rb.extend(transitions(3, seed=9))
    rb2.extend(transitions(3, seed=9))
    assert len(rb2) == n + 3
    torch.testing.assert_close(tree_priorities(rb2, 100), tree_priorities(rb, 100))


@pytest.mark.parametrize("prioritized", [True, False])
def test_direct_sampling_and_priority_writes_match_torchrl(prioritized):
    bufs = []
    for _ in range(2):
        rb = make_replay(capacity=50, prioritized=prioritized, batch_size=40, seed=11)
        rb.extend(transitions(30))
        bufs.append(rb)
    a, b = bufs
    torch.manual_seed(0)
    s1 = a.sample()
    torch.manual_seed(0)
    s2 = sample_batch(b)
    assert set(s1.keys(True, True)) == set(s2.keys(True, True))
    assert (s1 == s2).all()
    assert torch.unique(s1["index"]).numel() < 40  # duplicates present: the last one wins
    prio = torch.rand(40, generator=torch.Generator().manual_seed(2))
    s1["td_error"] = prio
    s2["td_error"] = prio.clone()
    a.update_tensordict_priority(s1)
    write_priorities(b, s2)
    if prioritized:
        torch.testing.assert_close(tree_priorities(b, 50), tree_priorities(a, 50))
        assert float(b.sampler._max_priority[0]) == pytest.approx(float(a.sampler._max_priority[0]))
    assert (a.sample() == sample_batch(b)).all()
