"""Robust closed-form fixes (consensus, per-reading noise, max_std), the calibrated UKF's partitioned sigma
points against the EKF in the small-covariance limit, the commanded regime, and the NIS summary."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, stats

from locmap.data.sim import demo_scenario
from locmap.estimation.gaussian import Gaussian
from locmap.localization.calibration import CalibratedStep, CommandCalibration, SensorCalibration
from locmap.localization.ekf import CalibratedLocalizer, first_fix, pose_from_landmarks
from locmap.models.sensors import RangeBearing
from locmap.pipelines import ekf_localization
from locmap.pipelines.ekf_localization import _nis_summary

LANDMARKS = np.array([[3.0, 1.0], [0.0, 5.0], [4.0, 4.0], [-3.0, -2.0], [5.0, -3.0], [-1.0, 6.0]])
R = np.diag([0.05**2, 0.01**2])


def test_consensus_fix_recovers_the_pose_with_a_third_of_the_readings_wrong():
    rng = np.random.default_rng(5)
    pose = np.array([0.5, -1.0, 0.4])
    z = RangeBearing().h(pose, LANDMARKS)
    z[[1, 4], 0] = rng.uniform(0.5, 8.0, 2)  # two of six readings are uniform outliers
    z[[1, 4], 1] = rng.uniform(-np.pi, np.pi, 2)
    ids = np.arange(6)
    j, _, fix = first_fix(np.zeros(6), ids, z, ids, LANDMARKS, R, 5.0, 4)
    assert j == 5 and fix.mean == pytest.approx(pose, abs=1e-9)
    # without enough consistent landmarks there is no fix
    assert first_fix(np.zeros(6), ids, z, ids, LANDMARKS, R, 5.0, 5) is None


def test_fix_noise_from_the_range_distortion_prior_weights_off_axis_ranges_down():
    # ranges shortened by the camera distortion (1 - 0.45 b^2), exact bearings: allowing for the distortion
    # prior (std 1 / rad^2) the Gauss-Newton fix leans on the bearings and lands near the truth
    pose = np.array([0.2, 0.3, 0.1])
    lm = np.array([[5.0, 3.0], [5.5, -2.5], [4.5, 0.5]])
    z = RangeBearing().h(pose, lm)
    z[:, 0] *= 1.0 - 0.45 * z[:, 1] ** 2
    ids = np.arange(3)
    R0 = np.diag([0.2**2, 0.02**2])
    plain = pose_from_landmarks(lm, z, R0)
    aware = first_fix(np.zeros(3), ids, z, ids, lm, R0, 5.0, 3, range_scale_std=(0.05, 1.0))
    err_plain = np.hypot(*(plain.mean[:2] - pose[:2]))
    err_aware = np.hypot(*(aware[2].mean[:2] - pose[:2]))
    assert err_aware < 0.5 * err_plain
    # and the fix is consistent with its own covariance (3-dof NEES under the 99.9% chi-square bound)
    e = aware[2].mean - pose
    assert e @ np.linalg.solve(aware[2].cov, e) < stats.chi2.ppf(0.999, 3)
    # a fix that does not determine the position to max_std is not taken
    assert (
        first_fix(np.zeros(3), ids, z, ids, lm, R, 5.0, 3, range_scale_std=(0.05, 1.0), max_std=1e-3) is None
    )


def test_weighted_fix_is_the_gauss_newton_minimum():
    rng = np.random.default_rng(7)
    pose = np.array([1.0, 2.0, -2.5])
    z = RangeBearing().h(pose, LANDMARKS) + rng.normal(size=(6, 2)) * [0.05, 0.01]
    Rk = np.array([np.diag([s**2, 0.01**2]) for s in (0.05, 0.5, 0.05, 0.2, 0.05, 1.0)])
    fix = pose_from_landmarks(LANDMARKS, z, Rk)
    H, _ = RangeBearing().jacobians(fix.mean, LANDMARKS)
    e = RangeBearing().residual(z, RangeBearing().h(fix.mean, LANDMARKS))
    grad = np.einsum("kji,kjl,kl->i", H, np.linalg.inv(Rk), e)
    assert np.max(np.abs(grad)) < 1e-6


def _belief(scale):
    rng = np.random.default_rng(3)
    x = np.concatenate(
        [[0.5, -0.3, 0.4, 0.95, 0.85, 0.02, 0.8, 0.6, 1.01, -0.4, 0.02, 0.01, 0.03], [0.05, -0.1, 0.0]]
    )
    A = rng.normal(size=(x.size, x.size)) * 0.05
    return x, scale * (A @ A.T + 1e-3 * np.eye(x.size))


def _pair(scale, alpha):
    x, P = _belief(scale)
    args = ([7, 8, 9], LANDMARKS[:3], R, CommandCalibration(), SensorCalibration(common_std=0.1), alpha)
    return (
        CalibratedLocalizer(Gaussian(x, P), *args, gate=None, estimator="ekf"),
        CalibratedLocalizer(Gaussian(x, P), *args, gate=None, estimator="ukf"),
    )


@pytest.mark.parametrize("u", [(0.02, 0.01), (0.0, -0.03)])  # moving, turning in place
def test_partitioned_ukf_agrees_with_the_ekf_for_a_small_covariance(u):
    # the unscented transform of a smooth model converges to the linearization as the spread shrinks: the
    # regression of the states outside the sigma points and the cross-covariances must match the EKF's
    scale = 1e-6
    ekf, ukf = _pair(scale, (1e-9, 1e-9, 1e-9, 1e-9))
    for f in (ekf, ukf):
        f.predict(u[0], u[1], 0.1)
    assert np.max(np.abs(ukf.P - ekf.P)) < 1e-3 * np.max(np.abs(ekf.P))
    assert ukf.x == pytest.approx(ekf.x, abs=1e-8)
    z = RangeBearing().h(ekf.x[:3], LANDMARKS[1]) + np.array([2e-3, -1e-3])
    for f in (ekf, ukf):
        assert f.observe(8, z) is True
    assert np.max(np.abs(ukf.P - ekf.P)) < 1e-3 * np.max(np.abs(ekf.P))
    assert ukf.x == pytest.approx(ekf.x, abs=1e-6)


def test_the_commanded_regime_holds_for_perturbed_commands():
    # an in-place turn perturbed by input noise on ds stays an in-place turn: k_s (0.6) scales the turn
    x = np.array([0.0, 0.0, 0.0, 1.0, 0.9, 0.0, 0.0, 0.6])
    u = np.array([[0.01, 0.2], [-0.01, 0.2], [0.0, 0.2]])
    step = CalibratedStep(CommandCalibration(), 0.1, (0.0, 0.2))
    assert step.f(x, u)[:, 2] == pytest.approx([0.12, 0.12, 0.12])
    # without the nominal command each perturbed command chooses its own regime
    assert CalibratedStep(CommandCalibration(), 0.1).f(x, u)[:, 2] == pytest.approx([0.18, 0.18, 0.12])


def test_nis_summary_of_consistent_innovations():
    rng = np.random.default_rng(11)
    nis = rng.chisquare(2, 20000)
    gate = 0.99
    limit = stats.chi2.ppf(gate, 2)
    truncated = integrate.quad(lambda v: v * stats.chi2.pdf(v, 2), 0, limit)[0] / gate
    s = _nis_summary(nis, gate)
    # the mean of accepted chi-square(2) values: 1.907; its Monte Carlo std ~ 1.9 / sqrt(20000)
    assert s["nis_mean"] == pytest.approx(truncated, abs=4 * 1.9 / np.sqrt(20000))
    assert s["nis_median"] == pytest.approx(stats.chi2.median(2), abs=0.05)
    assert s["nis_mean_all"] == pytest.approx(2.0, abs=0.06)
    assert _nis_summary(np.zeros(0), gate)["nis_mean"] is None


def test_nis_of_a_matched_model_is_consistent_on_the_simulator():
    # the simulator's noise is the filter's (white range 0.1 m, bearing 2 deg, wheel slip as input noise):
    # the accepted readings' NIS has the gated chi-square(2) mean 1.91 and median 1.39 (seeded, 60 s, ~1000
    # readings, so a band of a few Monte Carlo standard deviations)
    sim = {
        "calibrate": False,
        "lag": 0.0,
        "alpha": [0.0, 2 * 1e-4 / 0.235**2, 0.5e-4, 0.0],
        "range_std": 0.1,
        "bearing_std": np.radians(2.0),
    }
    rec = demo_scenario(seed=2, duration=60.0)
    pipeline = ekf_localization.PIPELINE
    res = pipeline.run(rec, pipeline.resolve(sim), np.random.default_rng(0), lambda it, **k: it)
    assert res.counters["used"] > 500
    assert 1.6 < res.extra_metrics["nis_mean"] < 2.2
    assert 1.1 < res.extra_metrics["nis_median"] < 1.7
