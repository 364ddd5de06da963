"""The env's obstacle slots with empty slots filled by copies of present obstacles.

The env writes ``MAX_OBSTACLES`` slots ``[active, position, half extents, one-hot shape]``, present
slots first; a scene with fewer obstacles leaves the rest at 0. ``repeat`` padding shows each
empty slot a present obstacle, cycling (:func:`padding_sources`); ``ordered`` keeps the slots'
order along the start-goal segment (:func:`ordered_sources`). The same world either way, in the
form a policy trained on 3 obstacles has seen. Used by the state observation
(:class:`rmpl.obs.RepeatObstaclePadding`) and the readout (:mod:`rmpl.perception.readout`).
"""

from __future__ import annotations

import torch

from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES


def padding_sources(active: torch.Tensor) -> torch.Tensor:
    """(..., M) bool -> (..., M) long: for each slot the present slot it shows under
    ``repeat`` padding (itself when present; empty slot j of n present: the (j mod n)-th present
    one, cycling in order); every slot is its own source in rows without any obstacle."""
    n = active.sum(-1, keepdim=True)
    # present slots first, in their order (stable sort of "is empty")
    order = torch.sort((~active).to(torch.int8), dim=-1, stable=True).indices
    j = torch.arange(active.shape[-1], device=active.device).expand_as(order)
    src_rank = torch.where(j < n, j, j % n.clamp_min(1))
    src = torch.gather(order, -1, src_rank)
    return torch.where(n > 0, src, j)


def ordered_sources(active: torch.Tensor) -> torch.Tensor:
    """(..., M) bool, present slots first -> (..., M) long: slot s shows present obstacle
    ``floor(s n / M)`` of the n present, so the slots keep the env's order along the start-goal
    segment (1 of 3: [0, 0, 0]; 2 of 3: [0, 0, 1]) where :func:`padding_sources` cycles
    ([0, 1, 0]); rows without any obstacle map every slot to itself."""
    m = active.shape[-1]
    n = active.sum(-1, keepdim=True)
    j = torch.arange(m, device=active.device).expand(active.shape)
    return torch.where(n > 0, torch.div(j * n, m, rounding_mode="floor"), j)


def repeat_padding(obstacles: torch.Tensor, src: torch.Tensor | None = None) -> torch.Tensor:
    """(..., M * F) slots [active, features...] -> the same with every empty slot replaced by a
    present one (:func:`padding_sources`); rows without any obstacle stay as they are."""
    ob = obstacles.unflatten(-1, (MAX_OBSTACLES, OBSTACLE_FEATURES))
    if src is None:
        src = padding_sources(ob[..., 0] > 0.5)
    out = torch.gather(ob, -2, src.unsqueeze(-1).expand_as(ob))
    return out.flatten(-2)


__all__ = ["ordered_sources", "padding_sources", "repeat_padding"]
