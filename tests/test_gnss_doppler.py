"""Doppler velocity and the velocity-aided smoother: closed forms, a simulated drive, and gnss-wls's default
against the phone's own fix on the 2023 log."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.datasets import load_recording
from locmap.errors import InputError
from locmap.geometry.wgs84 import ecef_to_enu
from locmap.pipelines import estimate
from locmap.positioning.doppler import doppler_velocity, velocity_smoothed
from locmap.positioning.multilateration import multilaterate

RECEIVER = np.array([-2684510.0, -4281390.0, 3878480.0])


def _constellation(rng, m=9):
    up = RECEIVER / np.linalg.norm(RECEIVER)
    d = rng.normal(size=(m, 3))
    d[np.sum(d * up, axis=1) < 0.2] *= -1.0  # above the horizon
    d /= np.linalg.norm(d, axis=1)[:, None]
    return RECEIVER + 2.2e7 * d, rng.normal(scale=2500.0, size=(m, 3))


def test_doppler_velocity_recovers_the_velocity_and_drops_an_outlier():
    rng = np.random.default_rng(1)
    sat, vs = _constellation(rng)
    v, drift = np.array([12.0, -3.0, 0.5]), 40.0
    e = (sat - RECEIVER) / np.linalg.norm(sat - RECEIVER, axis=1)[:, None]
    rates = np.sum(e * (vs - v), axis=1) + drift
    fix = doppler_velocity(RECEIVER, sat, vs, rates, 0.1)
    np.testing.assert_allclose(fix.x, [*v, drift], atol=1e-6)
    noisy = rates + rng.normal(scale=0.1, size=len(rates))
    noisy[3] += 20.0  # one rate 200 sigma off
    fix = doppler_velocity(RECEIVER, sat, vs, noisy, 0.1)
    assert np.linalg.norm(fix.x[:3] - v) < 0.3


def test_smoother_of_a_static_receiver_is_the_information_weighted_mean():
    rng = np.random.default_rng(2)
    n = 6
    z = RECEIVER + rng.normal(scale=3.0, size=(n, 3))
    A = rng.normal(size=(n, 3, 3))
    R = A @ np.swapaxes(A, 1, 2) + np.eye(3)
    x, P = velocity_smoothed(np.arange(n, dtype=float), z, R, np.zeros((n, 3)), np.zeros((n, 3, 3)), q=1e-12)
    info = np.linalg.inv(R)
    want_P = np.linalg.inv(info.sum(axis=0))
    want = want_P @ np.einsum("nij,nj->i", info, z)
    np.testing.assert_allclose(x, np.broadcast_to(want, (n, 3)), atol=1e-4)
    np.testing.assert_allclose(P[0], want_P, atol=1e-6)
    # an epoch without velocity uncouples its neighbours: the first three and the last three average apart
    v = np.zeros((n, 3))
    v[3] = np.nan
    x, _ = velocity_smoothed(np.arange(n, dtype=float), z, R, v, np.zeros((n, 3, 3)), q=1e-12)
    first = np.linalg.solve(info[:3].sum(axis=0), np.einsum("nij,nj->i", info[:3], z[:3]))
    np.testing.assert_allclose(x[0], first, atol=1e-3)


def test_smoother_on_a_simulated_drive_beats_the_epoch_fixes():
    """A turning drive at 15 m/s, 3 m code and 0.1 m/s rate noise over 60 epochs of 9 satellites: the
    smoothed fixes' 3-D RMSE is measured at 0.18 of the per-epoch WLS's."""
    rng = np.random.default_rng(3)
    sat, vs = _constellation(rng)
    n = 60
    t = np.arange(n, dtype=float)
    heading = 0.05 * t
    speed = 15.0
    east_north = np.column_stack([np.cos(heading), np.sin(heading), np.zeros(n)]) * speed
    vel = east_north @ np.array(
        [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    )  # a local frame is enough
    pos = RECEIVER + np.cumsum(np.vstack([np.zeros(3), (vel[1:] + vel[:-1]) / 2.0]), axis=0)
    fixes, covs, v, V = [], [], [], []
    for k in range(n):
        d = sat - pos[k]
        r = np.linalg.norm(d, axis=1)
        e = d / r[:, None]
        rho = r + 30.0 + rng.normal(scale=3.0, size=len(r))
        f = multilaterate(sat, rho, 3.0, x0=np.r_[pos[k] + 100.0, 0.0])
        fixes.append(f.x[:3])
        covs.append(f.cov[:3, :3])
        rates = np.sum(e * (vs - vel[k]), axis=1) + 5.0 + rng.normal(scale=0.1, size=len(r))
        g = doppler_velocity(f.x[:3], sat, vs, rates, 0.1)
        v.append(g.x[:3])
        V.append(g.cov[:3, :3])
    fixes = np.array(fixes)
    x, _ = velocity_smoothed(t, fixes, np.array(covs), np.array(v), np.array(V))
    raw = np.sqrt(np.mean(np.sum((fixes - pos) ** 2, axis=1)))
    smooth = np.sqrt(np.mean(np.sum((x - pos) ** 2, axis=1)))
    assert smooth < 0.4 * raw


def test_gnss_wls_default_beats_the_phone_on_the_2023_log(data):
    """Measured: 2.964 m horizontal RMSE against the phone's 3.247 m (per-epoch WLS 3.249 m); the 2021 log
    logs no pseudorange rates and keeps its per-epoch fixes, and gnss-ekf runs there without them."""
    rec = load_recording("android2023", data_dir=data)
    s = rec["pseudoranges"]
    truth = rec.groundtruth.interpolate(s.t).xyz
    phone = ecef_to_enu(s["phone_xyz"], *rec.metadata["enu_origin"]) - truth

    def horizontal(e):
        return np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2))

    r = estimate("gnss-wls", rec)
    assert r.counters["epochs_with_velocity"] == len(s)
    assert horizontal(r.mean - truth) < 0.95 * horizontal(phone)
    per_epoch = estimate("gnss-wls", rec, smoother="none")
    assert horizontal(r.mean - truth) < horizontal(per_epoch.mean - truth)
    old = load_recording("android2021", data_dir=data)
    a, b = estimate("gnss-wls", old), estimate("gnss-wls", old, smoother="none")
    assert a.counters["epochs_with_velocity"] == 0
    np.testing.assert_allclose(a.mean, b.mean, atol=1e-9)
    # gnss-ekf on the 2021 log runs on the pseudoranges alone (measured 2.07 m horizontal)
    ekf = estimate("gnss-ekf", old)
    old_truth = old.groundtruth.interpolate(ekf.t).xyz
    assert ekf.counters["rates_used"] == 0 and horizontal(ekf.mean - old_truth) < 2.5


@pytest.mark.parametrize("bad", ["shape", "time"])
def test_smoother_input_errors(bad):
    n = 3
    t = np.arange(n, dtype=float) if bad == "shape" else np.array([0.0, 0.0, 1.0])
    z = np.zeros((n, 2 if bad == "shape" else 3))
    with pytest.raises(InputError):
        velocity_smoothed(t, z, np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3)))
