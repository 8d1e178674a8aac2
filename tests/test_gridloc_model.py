"""Grid localization's models: correlated range errors entered per reading against the exact
generalized-least-squares information, and held commands driven as the robots drive them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from locmap.data.sim import demo_scenario
from locmap.errors import SettingsError
from locmap.localization.calibration import SPIN_SPEED
from locmap.pipelines.grid_localization import PIPELINE, _actual, _correlated


@pytest.mark.parametrize("dt, tau", [(0.24, 10.0), (0.5, 3.0), (2.0, 1.0)])
def test_per_reading_variance_gives_the_information_of_the_correlated_sequence(dt, tau):
    """N readings of a fixed quantity with a first-order Gauss-Markov error (covariance std^2 rho^|i-j|):
    the information 1^T Sigma^-1 1 of the whole sequence equals the sum of 1 / variance per reading."""
    std, n = 0.03, 40
    times = np.arange(n) * dt
    rho = math.exp(-dt / tau)
    sigma = std**2 * rho ** np.abs(np.subtract.outer(np.arange(n), np.arange(n)))
    exact = np.ones(n) @ np.linalg.solve(sigma, np.ones(n))
    previous = [None, *times[:-1].tolist()]
    ours = sum(1.0 / _correlated(std, t, p, tau) for t, p in zip(times.tolist(), previous, strict=True))
    assert ours == pytest.approx(exact, rel=1e-9)
    assert _correlated(std, 0.0, None, tau) == pytest.approx(std**2)
    assert _correlated(0.0, 1.0, 0.5, tau) == 0.0


def test_held_commands_turn_and_slow_down_as_the_robots_do():
    ds, dth = _actual(np.array([0.2, 0.5]), 0.1, 0.85, 0.6, 0.8)
    assert ds == pytest.approx((1.0 - 0.8 * 0.5) * 0.2 * 0.1) and dth == pytest.approx(0.85 * 0.05)
    ds, dth = _actual(np.array([0.5 * SPIN_SPEED, -1.0]), 0.1, 0.85, 0.6, 0.8)  # turning in place
    assert ds == pytest.approx(0.2 * 0.5 * SPIN_SPEED * 0.1) and dth == pytest.approx(-0.06)
    assert _actual(np.array([0.2, 0.0]), 0.5, 0.85, 0.6, 0.8) == pytest.approx([0.1, 0.0])


def test_bad_grid_settings_are_rejected():
    for key, value in (("turn_scale", [0.8]), ("range_error_tau", 0.0)):
        with pytest.raises(SettingsError, match=f"setting {key}: got"):
            PIPELINE.resolve({key: value})
    rec = demo_scenario(seed=0, duration=2.0)
    settings = PIPELINE.resolve({"range_model": [1.0, -1.0]})  # s + d = 0: a relation resolve cannot see
    with pytest.raises(SettingsError, match="range_model"):
        PIPELINE.run(rec, settings, np.random.default_rng(0), lambda it, **k: it)
