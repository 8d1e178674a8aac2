"""The calibrated models' fused scalar evaluations (the EKF's per-step calls) against their vectorized values
and against finite differences, in every command regime."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.estimation.jacobians import check_jacobians
from locmap.localization.calibration import CalibratedReading, CommandCalibration, LocalReading

X = np.array([0.5, -0.3, 3.0, 0.95, 0.85, 0.02, 1.1, 0.6])  # heading near pi: the arc wraps


@pytest.mark.parametrize("nominal", [None, (0.0, 0.02)])
@pytest.mark.parametrize(
    "u", [(0.02, 0.01), (0.0, -0.03), (0.0, 0.0), (0.03, -0.002 / 0.85), (-0.02, 0.3)]
)  # the 4th: a straight arc
def test_command_step_fused_evaluation_equals_f_and_finite_differences(u, nominal):
    step = CommandCalibration().step(0.1)
    if nominal is not None:
        step = type(step)(step.calibration, step.dt, nominal)
    new, F, G = step.f_and_jacobians(X, np.array(u))
    np.testing.assert_allclose(new, step.f(X, np.array(u)), rtol=0, atol=1e-15)
    if nominal is None or abs(u[0]) < 1e-3:  # f is smooth away from its regime switches
        check = check_jacobians(step, X, np.array(u), atol=1e-7, rtol=1e-6)
        assert check.passed, check.worst


def test_local_reading_equals_the_whole_state_reading_and_finite_differences():
    rng = np.random.default_rng(4)
    xy = np.array([3.0, 1.0])
    whole = CalibratedReading(xy, 2)
    x = np.concatenate([X, [1.01, -0.4, 0.02, 0.01, 0.03], rng.normal(0, 0.1, 4)])
    s = x[whole.states]
    zhat, H = LocalReading(xy).h_and_jacobian(s)
    np.testing.assert_allclose(zhat, whole.h(x), rtol=0, atol=1e-15)
    np.testing.assert_allclose(LocalReading(xy).h(np.stack([s, s])), np.stack([zhat, zhat]), atol=1e-15)
    full = np.zeros((2, x.size))
    full[:, whole.states] = H
    np.testing.assert_array_equal(whole.jacobian(x), full)
    assert check_jacobians(LocalReading(xy), s, atol=1e-7, rtol=1e-6).passed
