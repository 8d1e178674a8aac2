"""The GNSS-aided error-state EKF on simulated IMU + GNSS: Monte Carlo NEES and NIS inside their chi-square
bands, the RTS smoother's gain, and the non-holonomic constraint through a GNSS outage."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.evaluation.consistency import chi2_interval
from locmap.geometry import so3
from locmap.inertial import GnssIns, ImuNoise, NavFrame, NavState, run_aided
from locmap.inertial.simulate import FigureEight, simulate_run

FRAME = NavFrame(np.radians(45.5), np.radians(-73.4), 25.0)
PATH = FigureEight()
NOISE = ImuNoise(accel_noise=0.01, gyro_noise=1e-3, accel_bias_walk=1e-4, gyro_bias_walk=1e-5)
SIGMA0 = np.r_[[1.0] * 3, [0.1] * 3, np.radians([1.0, 1.0, 3.0]), [0.05] * 3, [1e-3] * 3]


def _run(seed, duration=60.0, outage=None, nhc_std=None, smooth=False):
    rng = np.random.default_rng(seed)
    sim = simulate_run(
        PATH, FRAME, duration, rng, rate=50.0, accel_noise=0.01, gyro_noise=1e-3, accel_bias=0.05,
        gyro_bias=1e-3, gnss_std=0.5, lever=(0.3, 0.1, 0.5),
    )  # fmt: skip
    P0 = np.diag(SIGMA0**2)
    e0 = SIGMA0 * rng.standard_normal(15)  # the initial error is a draw from P0
    p0, v0, _ = PATH.position(np.zeros(1))
    state = NavState(p0[0] - e0[:3], v0[0] - e0[3:6], so3.exp(-e0[6:9]) @ PATH.attitude(np.zeros(1))[0])
    filt = GnssIns(FRAME, state, P0, NOISE, ba=sim.ba - e0[9:12], bg=sim.bg - e0[12:15], record=True)
    keep = (
        np.ones(sim.gnss_t.shape, bool)
        if outage is None
        else (sim.gnss_t < outage[0]) | (sim.gnss_t > outage[1])
    )
    out = run_aided(
        filt, sim.t, sim.gyro, sim.accel, sim.gnss_t[keep], sim.gnss_p[keep], 0.25 * np.eye(3),
        lever=sim.lever, nhc_std=nhc_std, smooth=smooth,
    )  # fmt: skip
    return sim, out


def _errors(sim, track):
    k = np.searchsorted(sim.t, track.t - 1e-9)
    ok = (k < sim.t.shape[0]) & (np.abs(sim.t[np.minimum(k, sim.t.shape[0] - 1)] - track.t) < 1e-9)
    k = k[ok]
    R = so3.quat_to_matrix(track.quat[ok])
    e = np.concatenate(
        [
            sim.p[k] - track.p[ok], sim.v[k] - track.v[ok], so3.log(sim.R[k] @ np.swapaxes(R, 1, 2)),
            sim.ba - track.ba[ok], sim.bg - track.bg[ok],
        ],
        axis=1,
    )  # fmt: skip
    return track.t[ok], e, track.P[ok]


def test_monte_carlo_nees_and_nis_inside_chi_square_bands():
    runs = 8
    nees, nis = [], []
    for seed in range(runs):
        sim, out = _run(seed)
        t, e, P = _errors(sim, out.track)
        at_fix = np.isin(np.round(t, 6), np.round(sim.gnss_t, 6))
        nees.append(np.einsum("ki,ki->k", e, np.linalg.solve(P, e[..., None])[..., 0])[at_fix])
        nis.append(out.gnss_nis)
        assert out.accepted.all()
    nees, nis = np.array(nees), np.array(nis)
    lo, hi = chi2_interval(15, runs, 0.99)
    inside = np.mean((nees.mean(0) >= lo) & (nees.mean(0) <= hi))
    # 99% per-epoch band of the 8-run average: a consistent filter has ~99% of epochs inside
    assert inside >= 0.9, (inside, nees.mean())
    lo_all, hi_all = chi2_interval(15, nees.size, 0.99)
    assert lo_all <= nees.mean() <= hi_all * 1.05
    lo_nis, hi_nis = chi2_interval(3, nis.size, 0.99)
    assert lo_nis <= nis.mean() <= hi_nis


def test_smoother_beats_the_filter_and_stays_consistent():
    sim, out = _run(11, smooth=True)
    _, ef, _ = _errors(sim, out.track)
    _, es_, Ps = _errors(sim, out.smoothed)
    rmse = lambda e: np.sqrt(np.mean(np.sum(e[:, :3] ** 2, axis=1)))  # noqa: E731
    # fixes of 0.5 m per axis: the filter sits near them, the smoother averages them over its span
    assert rmse(es_) < 0.6 * rmse(ef)
    nees = np.einsum("ki,ki->k", es_, np.linalg.solve(Ps, es_[..., None])[..., 0])
    lo, hi = chi2_interval(15, nees.size, 0.999)
    assert nees.mean() < 1.5 * hi  # consecutive smoothed errors are correlated: a loose bound on the mean


def test_non_holonomic_constraint_holds_position_through_an_outage():
    outage = (40.0, 70.0)
    drift = {}
    for nhc in (None, 0.05):
        sim, out = _run(3, duration=75.0, outage=outage, nhc_std=nhc)
        t, e, P = _errors(sim, out.track)
        k = np.argmin(np.abs(t - outage[1]))
        drift[nhc] = np.linalg.norm(e[k, :3])
        # the filter knows it drifted: the error stays within 4 sigma of its covariance
        assert drift[nhc] < 4 * np.sqrt(np.trace(P[k][:3, :3]))
    assert drift[0.05] < 0.5 * drift[None], drift


def test_filter_rejects_bad_input():
    state = NavState(np.zeros(3), np.zeros(3), np.eye(3))
    with pytest.raises(InputError, match="positive"):
        ImuNoise(0.0, 1e-3, 1e-4, 1e-5)
    filt = GnssIns(FRAME, state, np.eye(15), NOISE, t0=1.0)
    with pytest.raises(InputError, match="increase"):
        filt.propagate(np.array([0.5]), np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(InputError, match="record"):
        filt.smooth()


def test_zero_velocity_updates_hold_a_standing_imu():
    rng = np.random.default_rng(5)
    R = so3.exp(np.array([0.01, -0.02, 0.7]))
    n, dt = 3000, 0.01  # 30 s at 100 Hz, no GNSS
    ba, bg = np.array([0.02, -0.03, 0.01]), np.array([2e-4, -1e-4, 3e-4])
    gyro = R.T @ FRAME.omega_ie + bg + 1e-3 / np.sqrt(dt) * rng.standard_normal((n, 3))
    accel = -R.T @ FRAME.gravity(np.zeros(3)) + ba + 0.01 / np.sqrt(dt) * rng.standard_normal((n, 3))
    t = dt * np.arange(1, n + 1)
    drift = {}
    for zupt in (False, True):
        filt = GnssIns(FRAME, NavState(np.zeros(3), np.zeros(3), R), np.diag(SIGMA0**2), NOISE, record=True)
        still = np.full(n, zupt)
        out = run_aided(filt, t, gyro, accel, np.empty(0), np.empty((0, 3)), np.eye(3), still=still)
        drift[zupt] = np.linalg.norm(out.track.p[-1])
        assert out.zupt_updates == (300 if zupt else 0)
    # unaided, a 0.03 m/s^2 accelerometer bias walks ~0.5 a t^2 = 14 m in 30 s; ZUPTs hold it to centimetres
    assert drift[False] > 5.0 and drift[True] < 0.05, drift
