"""The statistics of a results row: a pooled rate, its Wilson interval and its scene-clustered
standard error, and the mean +- std of the per-seed rates.

A row pools ``n`` trials: every seed (checkpoint) of the row, evaluated on the same scenes. The
pooled rate is ``p = sum_i y_i / n`` (``y_i = 1`` for a hit, e.g. a success). Two standard errors:

* binomial, ``sqrt(p (1 - p) / n)``: the trials as independent;
* scene-clustered: the seeds share the scenes, and seeds fail the same hard scenes, so the
  scenes are the independent units. With ``N`` scenes, ``n_s`` trials and ``Y_s`` hits on scene
  ``s``, the cluster-robust standard error of the ratio ``p = sum Y_s / sum n_s`` is

      SE_scenes = sqrt( N / (N - 1) * sum_s (Y_s - p n_s)^2 ) / sum_s n_s.

  With ``P`` trials on every scene and ``m_s = Y_s / P`` this is the standard error of the mean
  of the ``N`` scene means,

      SE_scenes = sqrt( sum_s (m_s - p)^2 / (N (N - 1)) ),

  which equals ``sqrt(p (1 - p) / (N - 1))`` for one seed and stays there however many seeds
  fail exactly the same scenes, while the binomial one shrinks as ``1 / sqrt(P)``; with
  independent failures the two agree. Undefined (None) for fewer than two scenes.

The Wilson 95% interval is the score interval of ``k = p n`` hits in ``n`` trials,

    (p + z^2 / 2n +- z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n),   z = 1.95996,

which, like the binomial error, treats the trials as independent (the protocol reports both).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

Z95 = 1.959963984540054


def wilson(k: float, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of the rate ``k / n`` (module docstring); (0, 1) for ``n = 0``."""
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    mid = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    den = 1 + z * z / n
    lo = 0.0 if k <= 0 else max(0.0, (mid - half) / den)
    return lo, 1.0 if k >= n else min(1.0, (mid + half) / den)


@dataclass(frozen=True)
class Pooled:
    rate: float
    trials: int
    scenes: int
    se_binomial: float
    se_scenes: float | None  # None: fewer than two scenes
    ci95: tuple[float, float]  # Wilson


def pooled(hits: Sequence[float], scenes: Sequence[Hashable]) -> Pooled:
    """The pooled rate of ``hits`` (1 / 0 per trial) with both standard errors and the Wilson
    interval; ``scenes[i]`` is trial i's scene (its cluster)."""
    if len(hits) != len(scenes):
        raise ValueError(f"{len(hits)} hits for {len(scenes)} scene keys")
    n = len(hits)
    if n == 0:
        raise ValueError("no trials")
    k = float(sum(hits))
    p = k / n
    count: dict[Hashable, list[float]] = {}
    for h, s in zip(hits, scenes):
        c = count.setdefault(s, [0.0, 0.0])
        c[0] += h
        c[1] += 1
    big_n = len(count)
    se = None
    if big_n >= 2:
        dev2 = sum((y - p * m) ** 2 for y, m in count.values())
        se = math.sqrt(big_n / (big_n - 1) * dev2) / n
    return Pooled(p, n, big_n, math.sqrt(p * (1 - p) / n), se, wilson(k, n))


def mean_std(values: Sequence[float]) -> tuple[float, float | None]:
    """Mean and sample standard deviation (``n - 1``) of per-seed rates; std None for one."""
    m = sum(values) / len(values)
    if len(values) < 2:
        return m, None
    return m, math.sqrt(sum((v - m) ** 2 for v in values) / (len(values) - 1))
