"""Shared pieces of the localization pipelines: command odometry against the closed-form arc, the
calibration prior's layout."""

import numpy as np

from locmap.estimation.gaussian import Gaussian
from locmap.localization.calibration import N_COMMAND, SensorCalibration, calibration_prior
from locmap.localization.ekf import command_odometry, fix_noise


def test_command_odometry_follows_the_constant_curvature_arc():
    v, w, dt = 0.3, 0.2, 0.05
    t_cmd = np.arange(0.0, 10.0, dt)
    t = np.array([0.0, 2.5, 7.5, 9.95])
    poses = command_odometry(t_cmd, np.full_like(t_cmd, v), np.full_like(t_cmd, w), t)
    exact = np.column_stack([v / w * np.sin(w * t), v / w * (1 - np.cos(w * t)), w * t])
    # the midpoint rule shortens each chord by sinc(w dt / 2): relative error (w dt)^2 / 24 per step
    assert np.allclose(poses[:, 2], exact[:, 2], atol=1e-12)
    assert np.max(np.abs(poses[:, :2] - exact[:, :2])) <= v * t[-1] * (w * dt) ** 2 / 24 + 1e-12
    assert np.max(np.abs(poses[:, :2] - exact[:, :2])) > 0


def test_command_odometry_without_commands_is_zero():
    assert np.array_equal(
        command_odometry(np.zeros(0), np.zeros(0), np.zeros(0), np.arange(3.0)), np.zeros((3, 3))
    )


def test_fix_noise_adds_the_window_motion():
    assert np.allclose(fix_noise(0.01, 0.001), np.diag([0.01 + 0.0025, 0.001 + (0.05 / 3) ** 2]))


def test_calibration_prior_layout():
    pose = Gaussian(np.array([1.0, 2.0, 0.5]), np.diag([0.1, 0.2, 0.3]) + 0.01)
    sensor = SensorCalibration(0.1, 0.2, 0.3, 0.4, 0.5)  # no common range error: its variance is 0
    prior = calibration_prior(pose, sensor, 4, (0.1, 0.3), 0.05, (0.8, 0.3), (0.6, 0.2))
    assert prior.mean.shape == (N_COMMAND + 5 + 4,)
    assert np.array_equal(prior.mean[:3], pose.mean) and np.array_equal(prior.cov[:3, :3], pose.cov)
    assert np.allclose(prior.mean[3:N_COMMAND], [1.0, 1.0, 0.0, 0.8, 0.6])
    assert np.allclose(np.diag(prior.cov)[3:N_COMMAND], np.array([0.1, 0.3, 0.05, 0.3, 0.2]) ** 2)
    assert np.allclose(prior.mean[N_COMMAND:], [1.0, 0, 0, 0, 0, 0, 0, 0, 0])
    assert np.allclose(
        np.diag(prior.cov)[N_COMMAND:], np.array([0.1, 0.2, 0.3, 0.4, 0.0, 0.5, 0.5, 0.5, 0.5]) ** 2
    )
    off = prior.cov - np.diag(np.diag(prior.cov))
    off[:3, :3] = 0
    assert not off.any()
