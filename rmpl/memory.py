"""Replay memory: TorchRL (prioritized) tensordict replay buffer.

Prioritized experience replay (Schaul et al. 2016), TorchRL's ``PrioritizedSampler``::

    P(i) = p_i^alpha / sum_j p_j^alpha,      p_i = |delta_i| + eps
    w_i  = (N P(i))^-beta / max_j (N P(j))^-beta = (p_i^alpha / min_j p_j^alpha)^-beta

A sampled batch carries ``"index"`` and ``w_i`` as ``"priority_weight"``; after an update the
learner writes ``|delta_i|`` under ``"td_error"`` (see :mod:`rmpl.loss`) and calls
``buffer.update_tensordict_priority(batch)``. New transitions enter with the largest priority
seen so far (1 before any update), so each is likely to be replayed at least once. Training
keeps ``beta`` at ``algo.beta`` (0.4) unless ``algo.beta_end`` is set; then it is annealed
linearly with :func:`anneal_beta` (``rmpl.train_settings.AlgoSettings.beta_schedule``), as the PER paper does
towards 1.

The buffer stores whatever tensordict is extended (the training loop leaves pixels out).
Checkpoints: ``buffer.state_dict()`` / ``load_state_dict()`` (in memory, priorities included) or
``buffer.dumps(dir)`` / ``loads(dir)`` (on disk: storage, sum/min trees, max priority, writer).
A buffer restored with ``loads`` must be built with the same ``capacity`` and ``prioritized``.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.data import (
    LazyMemmapStorage,
    LazyTensorStorage,
    TensorDictPrioritizedReplayBuffer,
    TensorDictReplayBuffer,
)
from torchrl.data.replay_buffers.samplers import PrioritizedSampler, RandomSampler

__all__ = [
    "NStep", "anneal_beta", "get_beta", "make_replay", "sample_batch", "set_beta", "update_rounds",
    "write_priorities",
]  # fmt: skip


def make_replay(
    capacity: int = 300_000,
    prioritized: bool = True,
    alpha: float = 0.6,
    beta: float = 0.4,
    batch_size: int = 64,
    device: str | torch.device = "cpu",
    scratch_dir: str | Path | None = None,
    eps: float = 1e-6,
    seed: int | None = None,
    generator: torch.Generator | None = None,
) -> TensorDictReplayBuffer:
    """Replay buffer of ``capacity`` transitions sampling ``batch_size`` at a time.

    Args:
        capacity: maximum number of transitions (paper: 300 000); FIFO beyond it.
        prioritized: PER (``TensorDictPrioritizedReplayBuffer``) or uniform replay.
        alpha, beta: PER exponents (module docstring); ``beta`` is annealed with :func:`set_beta`.
        batch_size: default size of ``sample()``.
        device: where the storage lives.
        scratch_dir: if given, memory-mapped storage (``LazyMemmapStorage``) in this folder
            instead of RAM (``LazyTensorStorage``).
        eps: added to ``|delta|`` before the power (PER's ``epsilon``).
        seed, generator: sampling RNG, a ``torch.Generator`` (or one seeded with ``seed``); it
            is saved and restored with the buffer state. Without either, TorchRL's prioritized
            sampler draws from NumPy's global RNG and the uniform one from torch's.
    """
    if generator is None and seed is not None:
        generator = torch.Generator().manual_seed(int(seed))
    if scratch_dir is not None:
        Path(scratch_dir).mkdir(parents=True, exist_ok=True)
        storage = LazyMemmapStorage(capacity, scratch_dir=str(scratch_dir), device=device)
    else:
        storage = LazyTensorStorage(capacity, device=device)
    if prioritized:
        return TensorDictPrioritizedReplayBuffer(
            alpha=alpha,
            beta=beta,
            eps=eps,
            storage=storage,
            batch_size=batch_size,
            priority_key="td_error",
            generator=generator,
        )
    return TensorDictReplayBuffer(
        storage=storage,
        sampler=RandomSampler(),
        batch_size=batch_size,
        priority_key="td_error",
        generator=generator,
    )


def _sampler(buffer: TensorDictReplayBuffer) -> PrioritizedSampler | None:
    s = buffer.sampler
    return s if isinstance(s, PrioritizedSampler) else None


def get_beta(buffer: TensorDictReplayBuffer) -> float | None:
    """Current importance-sampling exponent (``None`` for uniform replay)."""
    s = _sampler(buffer)
    return None if s is None else float(s.beta)


def set_beta(buffer: TensorDictReplayBuffer, beta: float) -> None:
    """Set the sampler's ``beta`` (no-op for uniform replay)."""
    s = _sampler(buffer)
    if s is not None:
        if beta < 0:
            raise ValueError(f"beta must be >= 0, got {beta}")
        s.beta = float(beta)


def anneal_beta(
    buffer: TensorDictReplayBuffer,
    step: int,
    total_steps: int,
    beta0: float = 0.4,
    beta1: float = 1.0,
) -> float:
    """Linear schedule ``beta = beta0 + (beta1 - beta0) min(step / total_steps, 1)``; sets and returns it."""
    frac = min(max(step, 0) / max(total_steps, 1), 1.0)
    beta = beta0 + (beta1 - beta0) * frac
    set_beta(buffer, beta)
    return beta


def _direct(buffer) -> bool:
    """True for the plain buffers :func:`make_replay` builds (no transforms, in-process sampler)."""
    return (
        type(buffer) in (TensorDictPrioritizedReplayBuffer, TensorDictReplayBuffer)
        and type(buffer.sampler) in (PrioritizedSampler, RandomSampler)
        and len(buffer.transform) == 0
        and isinstance(getattr(buffer.storage, "_storage", None), TensorDictBase)
    )


def sample_batch(buffer: TensorDictReplayBuffer, batch_size: int | None = None) -> TensorDictBase:
    """``buffer.sample(batch_size)`` for the buffers built here, without the generic path.

    Same sampler call (same RNG stream, same ``"index"`` and ``"priority_weight"`` entries),
    same storage rows; it skips the generic buffer's locks, transform hook and sample counters
    (about 0.1 ms of the 4 ms update). Other buffers go through ``buffer.sample``.
    """
    if not _direct(buffer):
        return buffer.sample(batch_size)
    n = batch_size if batch_size is not None else buffer.batch_size
    index, info = buffer.sampler.sample(buffer.storage, n)
    data = buffer.storage._storage[index]
    data.set("index", index)
    for key, val in info.items():
        data.set(key, torch.as_tensor(val))
    return data


def write_priorities(buffer: TensorDictReplayBuffer, batch: TensorDictBase) -> None:
    """``buffer.update_tensordict_priority(batch)`` (no-op for uniform replay).

    Reads ``batch["index"]`` and ``batch[buffer.priority_key]`` and makes the same sampler call
    as TorchRL: an index drawn twice keeps the priority of its last occurrence.
    """
    if not _direct(buffer):
        buffer.update_tensordict_priority(batch)
        return
    sampler = buffer.sampler
    if isinstance(sampler, PrioritizedSampler):
        prio = batch.get(buffer.priority_key).reshape(-1)
        sampler.update_priority(batch.get("index"), prio, storage=buffer.storage)


# --------------------------------------------------------------------------- what enters the replay, and when it is sampled
class NStep:
    """n-step transitions: R = sum_k gamma^k r_{t+k}, next = s_{t+m}, ``steps_to_next_obs`` = m."""

    def __init__(self, n: int, gamma: float):
        self.n, self.gamma = n, gamma
        self.buf: deque[TensorDictBase] = deque()

    def push(self, tr: TensorDictBase) -> list[TensorDictBase]:
        self.buf.append(tr)
        out = []
        done = bool(tr["next", "done"])
        if len(self.buf) == self.n or done:
            out.append(self._emit())
        if done:
            while self.buf:
                out.append(self._emit())
        return out

    def _emit(self) -> TensorDictBase:
        first = self.buf[0]
        last = self.buf[-1]
        ret = sum((self.gamma**k) * tr["next", "reward"] for k, tr in enumerate(self.buf))
        m = len(self.buf)
        tr = first.clone()
        tr["next"] = last["next"].clone()
        tr["next", "reward"] = ret
        tr["steps_to_next_obs"] = torch.tensor([m], dtype=torch.int64)
        self.buf.popleft()
        return tr


def update_rounds(step: int, n: int, every: int) -> int:
    """Update rounds due after the env steps ``step - n + 1 .. step``: one per step that is a
    multiple of ``every`` (``algo.update_every``; 1: every step), each of ``algo.utd`` updates.
    The update-to-data ratio is ``utd / every``; counted from the step, so a resumed run keeps
    the same schedule."""
    return step // every - (step - n) // every
