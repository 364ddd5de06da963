"""rmpl.studies.latent_over_time: the held-out probe and its bad input."""

import subprocess
import sys

import numpy as np
import pytest

from rmpl.studies.latent_over_time import probe_r2


def test_probe_r2_is_one_for_a_linear_target_and_near_zero_for_noise():
    rng = np.random.default_rng(0)
    z = rng.normal(size=(400, 16))
    w = rng.normal(size=(16, 2))
    y = np.c_[z @ w[:, 0] + 3.0, z @ w[:, 1] - 1.0]
    np.testing.assert_allclose(probe_r2(z, y), [1.0, 1.0], atol=1e-9)
    noise = rng.normal(size=(400, 3))
    assert np.all(np.abs(probe_r2(z, noise)) < 0.15)  # held out: no fit to chance
    # a target half explained: R^2 about the explained share of the variance
    zz = rng.normal(size=(4000, 16))
    half = zz[:, :1] + rng.normal(size=(4000, 1))
    assert probe_r2(zz, half)[0] == pytest.approx(0.5, abs=0.05)


def test_too_few_episodes_is_a_usage_error():
    r = subprocess.run(
        [sys.executable, "-m", "rmpl.studies.latent_over_time", "--episodes", "3"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2 and "--episodes must be at least 10" in r.stderr
