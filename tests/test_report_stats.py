"""rmpl.report.stats and rmpl.report.bars: the pooled rate, its Wilson interval and its
scene-clustered standard error (checked by hand, by its identities and by simulation), the
per-seed mean +- std, and the outcome shares."""

import math

import numpy as np
import pytest

from rmpl.report import bars, stats

Z = 1.959963984540054


# --------------------------------------------------------------------------- statistics
def _pool(fails: dict[str, set], scenes: list) -> stats.Pooled:
    """The pooled failure rate of policies (seeds) that each ran every scene once."""
    hits = [float(s in f) for f in fails.values() for s in scenes]
    return stats.pooled(hits, [s for _ in fails for s in scenes])


def test_pooled_standard_errors_by_hand():
    # 4 scenes, a fails {0}, b fails {0, 1}: m = [1, 1/2, 0, 0], p = 3/8
    out = _pool({"a": {0}, "b": {0, 1}}, [0, 1, 2, 3])
    assert out.rate == pytest.approx(3 / 8) and out.trials == 8 and out.scenes == 4
    assert out.se_binomial == pytest.approx(math.sqrt(3 / 8 * 5 / 8 / 8))
    dev2 = (5 / 8) ** 2 + (1 / 8) ** 2 + 2 * (3 / 8) ** 2  # = 44 / 64
    assert out.se_scenes == pytest.approx(math.sqrt(dev2 / (4 * 3)))


def test_one_policy_and_identical_failures_keep_the_one_policy_se():
    scenes = list(range(20))
    one = _pool({"a": {1, 4, 9, 16}}, scenes)
    p = 4 / 20
    assert one.se_scenes == pytest.approx(math.sqrt(p * (1 - p) / 19))
    five = _pool({k: {1, 4, 9, 16} for k in "abcde"}, scenes)
    assert five.rate == pytest.approx(p) and five.se_scenes == pytest.approx(one.se_scenes)
    assert five.se_binomial == pytest.approx(one.se_binomial / math.sqrt(5))


def test_clustered_se_matches_binomial_only_when_failures_are_independent():
    rng = np.random.default_rng(0)
    scenes = list(range(4000))
    indep = {str(i): {s for s in scenes if rng.random() < 0.1} for i in range(3)}
    out = _pool(indep, scenes)
    assert out.se_scenes == pytest.approx(out.se_binomial, rel=0.1)
    hard = {s for s in scenes if rng.random() < 0.1}  # every policy fails the same hard scenes
    shared = _pool({str(i): hard for i in range(3)}, scenes)
    assert shared.se_scenes == pytest.approx(math.sqrt(3) * shared.se_binomial, rel=0.05)


def test_clustered_se_with_unequal_trials_per_scene_is_the_ratio_estimator():
    # scene 0: 3 trials, 2 hits; scene 1: 1 trial, 0 hits; scene 2: 2 trials, 2 hits
    hits, scenes = [1, 1, 0, 0, 1, 1], [0, 0, 0, 1, 2, 2]
    out = stats.pooled(hits, scenes)
    p = 4 / 6
    dev2 = (2 - 3 * p) ** 2 + (0 - p) ** 2 + (2 - 2 * p) ** 2
    assert out.se_scenes == pytest.approx(math.sqrt(3 / 2 * dev2) / 6)
    assert stats.pooled([1], [0]).se_scenes is None  # one scene: undefined
    with pytest.raises(ValueError):
        stats.pooled([1, 0], [0])


@pytest.mark.parametrize("k,n", [(0, 50), (8, 50), (46, 50), (50, 50), (225, 250), (1, 3)])
def test_wilson_is_the_score_interval(k, n):
    lo, hi = stats.wilson(k, n)
    p = k / n
    # the interval's ends are the two roots in q of (p - q)^2 = z^2 q (1 - q) / n
    for q in (lo, hi):
        if 0 < q < 1:
            assert (p - q) ** 2 == pytest.approx(Z * Z * q * (1 - q) / n, abs=1e-12)
    assert lo <= p <= hi
    if k == 0:
        assert lo == 0 and hi == pytest.approx(Z * Z / (n + Z * Z))


def test_mean_std_is_the_sample_std():
    m, s = stats.mean_std([0.9, 0.98, 0.92, 0.92, 0.88])
    assert m == pytest.approx(0.92) and s == pytest.approx(
        np.std([90, 98, 92, 92, 88], ddof=1) / 100
    )
    assert stats.mean_std([0.5]) == (0.5, None)


def test_shares_add_up_and_split_failures_by_collision():
    t = [{"outcome": "success"}, {"outcome": "near_goal"}, {"outcome": "failure", "collided": True},
         {"outcome": "failure", "collided": False}, {"outcome": "success"}]  # fmt: skip
    s = bars.shares(t)
    assert s == {"success": 0.4, "near_goal": 0.2, "failure_collision": 0.2, "failure_other": 0.2}
    with pytest.raises(ValueError, match="unknown outcome"):
        bars.shares([{"outcome": "crash"}])
