"""The command lag as a filter state: the held-command integrals and their lag derivatives, LaggedStep's
Jacobians against finite differences, a seeded Monte Carlo in which the calibrated EKF and UKF recover a known
lag and command scales from a zero-lag prior (NEES and NIS inside their chi-square bands), and the lag learned
on a MR.CLAM excerpt against the one the Vicon truth shows."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from locmap.data.datasets import load_recording
from locmap.estimation.gaussian import Gaussian
from locmap.estimation.jacobians import check_jacobians
from locmap.geometry.angles import wrap
from locmap.localization.calibration import (
    N_FIXED,
    CalibratedStep,
    CommandCalibration,
    SensorCalibration,
    calibration_prior,
)
from locmap.localization.ekf import CalibratedLocalizer
from locmap.localization.lag import HeldCommands, LaggedStep
from locmap.models.motion import Unicycle
from locmap.pipelines import ekf_localization

LANDMARKS = np.array([[3.0, 1.0], [0.0, 5.0], [4.0, 4.0], [-2.0, 2.0], [1.0, -3.0]])
ALPHA = (0.01, 0.001, 0.001, 0.0001)
R = np.diag([0.05, 0.02]) ** 2


def test_held_increments_and_their_lag_derivatives():
    held = HeldCommands([0.0, 1.0, 2.0], [1.0, 2.0, 0.5], [0.1, -0.1, 0.0])
    ds, dth, rs, rth = held.increments(np.array([0.5, 1.5]), np.array([1.5, 2.5]), 0.2)
    # acting from 0.2, 1.2, 2.2: [0.5, 1.5] holds 1.0 m/s for 0.7 s and 2.0 for 0.3 s
    assert ds == pytest.approx([0.7 * 1.0 + 0.3 * 2.0, 0.7 * 2.0 + 0.3 * 0.5])
    assert dth == pytest.approx([0.07 - 0.03, -0.07])
    assert rs == pytest.approx([1.0 - 2.0, 2.0 - 0.5]) and rth == pytest.approx([0.2, -0.1])
    h = 1e-6  # the derivative is the one-sided limit away from a command switch
    ds_h = held.increments(np.array([0.5, 1.5]), np.array([1.5, 2.5]), 0.2 + h)[0]
    assert (ds_h - ds) / h == pytest.approx(rs, abs=1e-6)
    assert held.increments(-1.0, -0.5, 0.0)[0] == 0.0  # nothing before the first command


@pytest.mark.parametrize("u", [(0.02, 0.01), (0.0, -0.03), (0.03, 0.0)])
def test_lagged_step_jacobians_equal_finite_differences(u):
    x = np.array([0.5, -0.3, 3.0, 0.95, 0.85, 0.02, 1.1, 0.6, 0.23])
    step = LaggedStep(CalibratedStep(CommandCalibration(), 0.1), (-0.1, 0.2), 0.2)
    new, F, G = step.f_and_jacobians(x, np.array(u))
    np.testing.assert_allclose(new, step.f(x, np.array(u)), atol=1e-15)
    np.testing.assert_allclose(step.f(np.stack([x, x]), np.array(u))[1], new, atol=1e-15)
    check = check_jacobians(step, x, np.array(u), atol=1e-7, rtol=1e-6)
    assert check.passed, check.worst
    # at the reference lag the step is CalibratedStep's
    x[8] = 0.2
    np.testing.assert_allclose(step.f(x, np.array(u))[:8], step.step.f(x[:8], np.array(u)), atol=1e-15)


TRUE_LAG, TRUE_KV, TRUE_KW = 0.25, 0.95, 0.85


def _simulate(rng, duration=60.0, dt=0.1):
    """Held commands (new every 0.5-2 s) and the truth they drive, acting TRUE_LAG late with scales
    k_v, k_w and the unicycle input noise of ALPHA; readings of every landmark each 0.2 s."""
    tc = np.cumsum(rng.uniform(0.5, 2.0, 120))
    tc = np.concatenate([[0.0], tc[tc < duration]])
    v, w = rng.uniform(0.0, 0.25, len(tc)), rng.uniform(-0.6, 0.6, len(tc))
    held = HeldCommands(tc, v, w)
    times = np.arange(0.0, duration, dt)
    ds, dth, _, _ = held.increments(times[:-1], times[1:], TRUE_LAG)
    calib = CommandCalibration((0.0, 0.0), 0.0)
    x = np.array([0.0, 0.0, 0.0, TRUE_KV, TRUE_KW, 0.0, 0.0, 1.0])
    poses = [x[:3].copy()]
    for k in range(len(ds)):
        U = Unicycle().input_noise(np.array([ds[k], dth[k]]), ALPHA)
        x = CalibratedStep(calib, dt).f(x, rng.multivariate_normal([ds[k], dth[k]], U))
        poses.append(x[:3].copy())
    return held, times, np.array(poses)


def _run(estimator, rng):
    held, times, poses = _simulate(rng)
    M = len(LANDMARKS)
    sensor = SensorCalibration(0.0, 0.0, 0.0, 0.0, 0.0)
    start = Gaussian(poses[0] + rng.normal(0, 0.01, 3), np.diag([1e-4, 1e-4, 1e-4]))
    prior = calibration_prior(start, sensor, M, (0.1, 0.2), 0.0, (0.0, 0.0), (1.0, 0.0), lag=(0.0, 0.3))
    filt = CalibratedLocalizer(
        prior, np.arange(M), LANDMARKS, R, CommandCalibration((0.0, 0.0), 0.0), sensor, ALPHA,
        gate=None, estimator=estimator, lag=True,
    )  # fmt: skip
    for k in range(1, len(times)):
        ds, dth, rs, rth = held.increments(times[k - 1], times[k], filt.lag)
        filt.predict(float(ds), float(dth), 0.1, (float(rs), float(rth)))
        if k % 2 == 0:
            d = LANDMARKS - poses[k, :2]
            z = np.column_stack([np.hypot(*d.T), wrap(np.arctan2(d[:, 1], d[:, 0]) - poses[k, 2])])
            for i in range(M):
                filt.observe(i, z[i] + rng.multivariate_normal(np.zeros(2), R))
    truth = np.concatenate([poses[-1], [TRUE_KV, TRUE_KW, TRUE_LAG]])
    keep = np.r_[0:5, N_FIXED + M]
    e = filt.x[keep] - truth
    e[2] = wrap(e[2])
    filt.record(times[-1])
    nis = filt.run().nis
    return e, float(e @ np.linalg.solve(filt.P[np.ix_(keep, keep)], e)), nis[len(nis) // 3 :]


@pytest.mark.parametrize("estimator", ["ekf", "ukf"])
def test_the_filter_recovers_a_known_lag_and_scales_from_a_zero_lag_prior(estimator):
    rng = np.random.default_rng(7)
    runs = [_run(estimator, rng) for _ in range(6)]
    errors = np.array([r[0] for r in runs])
    nees = np.array([r[1] for r in runs])
    nis = np.concatenate([r[2] for r in runs])
    n = len(runs)
    # the lag 0.25 s from a prior of 0 +- 0.3 s, to a few hundredths
    assert np.abs(errors[:, 5]).max() < 0.03
    assert np.abs(errors[:, 3:5]).max() < 0.05  # the speed and turn-rate scales
    # the final (pose, k_v, k_w, lag) NEES summed over the runs lies in chi2(6 n)'s 99% band
    lo, hi = chi2.ppf([0.005, 0.995], 6 * n)
    assert lo <= nees.sum() <= hi
    # the NIS of the readings after the first 20 s (the lag learned) in chi2(2 K) / K's 99% band
    lo, hi = chi2.ppf([0.005, 0.995], 2 * len(nis)) / len(nis)
    assert lo <= nis.mean() <= hi


def _vicon_turn_lag(rec, grid=0.02):
    """The shift of the Vicon turn rate behind the commanded one that maximizes their correlation [s]."""
    cmd = rec["velocity"]
    gt = rec.groundtruth
    t = np.arange(max(gt.t[0], cmd.t[0]) + 1, min(gt.t[-1], cmd.t[-1]) - 1, grid)
    w_true = np.gradient(np.unwrap(gt.interpolate(t).planar[:, 2]), grid)
    w_cmd = cmd["omega"][np.searchsorted(cmd.t, t, side="right") - 1]
    shifts = np.arange(0, 30)
    corr = [np.corrcoef(w_true[s:], w_cmd[: len(t) - s])[0, 1] for s in shifts]
    return shifts[int(np.argmax(corr))] * grid


def test_the_lag_is_learned_on_a_mrclam_excerpt_from_a_zero_prior(data):
    rec = load_recording("mrclam7", robot=2, data_dir=data)
    ex = rec.between(rec.span[0] + 60.0, rec.span[0] + 300.0)
    pipeline = ekf_localization.PIPELINE
    settings = pipeline.resolve({"lag": 0.0, "lag_std": 0.3})
    res = pipeline.run(ex, settings, np.random.default_rng(0), lambda it, **k: it)
    lag, std = res.extra_metrics["final_lag"], res.extra_metrics["final_lag_std"]
    # the truth, which the filter never sees, puts the turn rate 0.16-0.2 s behind the command
    assert abs(lag - _vicon_turn_lag(ex)) < 0.08 and 0.0 < std < 0.05
