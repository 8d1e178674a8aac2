"""UMBmark on a simulated robot with known E_d, E_b, and the Kalman-filter calibration of commanded velocities
against a synthetic reference with known parameters."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.geometry import se2
from locmap.models.drives import DifferentialDrive
from locmap.odometry.calibration import calibrate_velocity, integrate_held
from locmap.odometry.umbmark import calibrate, estimate, square_run

NOISE = {"k": 2e-7, "bump_rate": 0.01, "bump_std": 0.002}


@pytest.mark.parametrize(("E_d", "E_b"), [(1.002, 0.99), (0.9985, 1.012)])
def test_umbmark_estimates_within_10_percent_and_correction_cuts_return_error_10x(E_d, E_b):
    actual, nominal = DifferentialDrive(0.34, E_d=E_d, E_b=E_b), DifferentialDrive(0.34)
    rng = np.random.default_rng(7)
    drive, results = calibrate(actual, nominal, 4.0, 5, rng, iterations=2, **NOISE)
    assert abs((drive.E_d - 1) - (E_d - 1)) < 0.1 * abs(E_d - 1)
    assert abs((drive.E_b - 1) - (E_b - 1)) < 0.1 * abs(E_b - 1)
    cw = [square_run(actual, drive, 4.0, "cw", rng, **NOISE) for _ in range(5)]
    ccw = [square_run(actual, drive, 4.0, "ccw", rng, **NOISE) for _ in range(5)]
    assert estimate(cw, ccw, 4.0, 0.34).max_return_error < 0.1 * results[0].max_return_error


def test_umbmark_errorless_robot_returns_exactly():
    drive = DifferentialDrive(0.34)
    run = square_run(drive, drive, 4.0, "cw")
    np.testing.assert_allclose(run.return_error, 0.0, atol=1e-12)
    np.testing.assert_allclose(run.true_path[-1, :2], 0.0, atol=1e-12)
    res = estimate([run], [square_run(drive, drive, 4.0, "ccw")], 4.0, 0.34)
    assert res.E_d == pytest.approx(1.0) and res.E_b == pytest.approx(1.0)


def test_umbmark_wheelbase_error_alone_gives_alpha_in_closed_form():
    """A turn of pi/2 becomes pi / (2 E_b): alpha = pi/2 (1 - 1/E_b), and beta = 0 by symmetry."""
    actual, nominal = DifferentialDrive(0.34, E_b=1.005), DifferentialDrive(0.34)
    res = estimate(
        [square_run(actual, nominal, 4.0, "cw")], [square_run(actual, nominal, 4.0, "ccw")], 4.0, 0.34
    )
    assert res.alpha == pytest.approx(np.pi / 2 * (1 - 1 / 1.005), rel=0.03)
    assert abs(res.beta) < 1e-12


def test_umbmark_bad_arguments():
    d = DifferentialDrive(0.3)
    with pytest.raises(InputError, match="direction"):
        square_run(d, d, 4.0, "up")
    with pytest.raises(InputError, match="rng"):
        square_run(d, d, 4.0, "cw", k=1e-6)


def test_kalman_calibration_recovers_known_velocity_errors():
    rng = np.random.default_rng(3)
    true = np.array([0.9, 0.95, -0.01])
    dt = 1 / 50
    n = 50 * 300
    t = np.arange(n) * dt
    v = 0.3 + 0.1 * np.sin(0.05 * t)
    w = 0.4 * np.sin(0.13 * t) + 0.1 * rng.standard_normal(n)
    # the reference: the true motion (calibrated commands), sampled every step, from a start pose
    step = np.column_stack([true[0] * v * dt, (true[1] * w + true[2]) * dt])
    poses = np.zeros((n + 1, 3))
    poses[0] = [1.0, 2.0, 0.5]
    for k in range(n):
        poses[k + 1] = se2.compose(
            poses[k], integrate_held(step[k : k + 1, 0] / dt, step[k : k + 1, 1] / dt, [dt])
        )
    ref_t = np.append(t, n * dt)
    res = calibrate_velocity(
        t, np.column_stack([v, w]), ref_t, poses, window=2.0, R=np.diag([1e-3, 1e-3, 1e-3]) ** 2
    )
    sd = np.sqrt(np.diag(res.cov))
    assert np.all(np.abs(res.mean - true) < 1e-3), (res.mean, sd)
    assert res.rejected == 0
