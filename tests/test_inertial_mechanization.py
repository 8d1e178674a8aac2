"""Strapdown mechanization and the navigation frame against closed forms: constant-rate and coning attitude,
a stationary IMU (gravity and the Earth's rate cancel), constant acceleration, published normal gravity."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.geometry import so3, wgs84
from locmap.inertial import ENU_TO_NED, NavFrame, NavState, normal_gravity, strapdown
from locmap.inertial import errorstate as es
from locmap.inertial.alignment import so3_angle
from locmap.inertial.kernels import covariance_steps, joseph_update, rodrigues

LAT, LON, H = np.radians(45.5), np.radians(-73.4), 25.0


def _state(R=None, v=(0.0, 0.0, 0.0)):
    return NavState(np.zeros(3), np.asarray(v, float), np.eye(3) if R is None else R)


def test_normal_gravity_matches_published_values():
    # NIMA TR8350.2 table 3.4: normal gravity on the ellipsoid at the equator and at the poles
    assert normal_gravity(0.0, 0.0) == pytest.approx(9.7803253359, abs=1e-10)
    assert normal_gravity(np.pi / 2, 0.0) == pytest.approx(9.8321849378, abs=1e-9)
    # free-air gradient near the surface: about -3.086e-6 s^-2
    grad = (normal_gravity(LAT, 100.0) - normal_gravity(LAT, 0.0)) / 100.0
    assert grad == pytest.approx(-3.086e-6, rel=3e-3)


def test_frame_gravity_points_down_at_the_origin_and_tilts_with_the_plumb_line():
    frame = NavFrame(LAT, LON, H)
    np.testing.assert_allclose(frame.gravity(np.zeros(3)), [0, 0, -normal_gravity(LAT, H)], atol=1e-12)
    # 1 km east the plumb line leans toward the origin by about 1 km / N(lat) rad
    g = frame.gravity(np.array([1000.0, 0.0, 0.0]))
    _, n = wgs84.radii_of_curvature(LAT)
    assert -g[0] / -g[2] == pytest.approx(1000.0 / (n + H), rel=1e-3)


def test_frame_conversions_round_trip_and_ned():
    frame = NavFrame(LAT, LON, H)
    p = np.array([[120.0, -45.0, 3.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(frame.from_geodetic(*frame.to_geodetic(p)), p, atol=1e-8)
    ned = wgs84.ecef_to_ned(wgs84.enu_to_ecef(p, LAT, LON, H), LAT, LON, H)
    np.testing.assert_allclose(p @ ENU_TO_NED.T, ned, atol=1e-8)
    np.testing.assert_allclose(frame.omega_ie, wgs84.OMEGA_E * np.array([0, np.cos(LAT), np.sin(LAT)]))
    assert not np.any(NavFrame(LAT, LON, H, earth_rate=False).omega_ie)
    with pytest.raises(InputError, match="lat"):
        NavFrame(2.0, 0.0, 0.0)


def test_compiled_rodrigues_equals_so3_exp_small_and_large():
    rng = np.random.default_rng(2)
    phi = np.concatenate([rng.normal(size=(20, 3)), 1e-6 * rng.normal(size=(5, 3)), np.zeros((1, 3))])
    np.testing.assert_allclose(np.array([rodrigues(x) for x in phi]), so3.exp(phi), atol=1e-14)


def test_compiled_covariance_steps_equal_the_error_model_discretized():
    rng = np.random.default_rng(4)
    frame = NavFrame(LAT, LON, H)
    R = so3.exp(rng.normal(size=(4, 3)))
    f = rng.normal(size=(4, 3)) + [0.0, 0.0, 9.8]
    spans = np.array([0.05, 0.05, 0.03, 0.1])
    q = rng.uniform(1e-6, 1e-3, size=4)
    Qc = np.diag(np.repeat(q, 3))
    A = rng.normal(size=(15, 15))
    P = A @ A.T + np.eye(15)
    Ps, Phis = covariance_steps(P, R, f, spans, frame.omega_ie, np.r_[np.zeros(3), np.diag(Qc)], 300.0, 80.0)
    for j in range(4):
        F = es.error_dynamics(R[j], f[j], frame.omega_ie, 300.0, 80.0)
        Phi, Qd = es.discretize(F, es.noise_input(R[j]), Qc, spans[j])
        P = Phi @ P @ Phi.T + Qd
        np.testing.assert_allclose(Phis[j], Phi, atol=1e-14)
        np.testing.assert_allclose(Ps[j], P, rtol=1e-12, atol=1e-12)


def test_compiled_joseph_update_equals_the_textbook_update():
    rng = np.random.default_rng(6)
    A = rng.normal(size=(15, 15))
    P, H = A @ A.T + np.eye(15), rng.normal(size=(3, 15))
    R, nu = np.diag([0.3, 0.2, 0.5]), rng.normal(size=3)
    dx, Pn, S, K, nis, logdet = joseph_update(P, H, R, nu)
    S_ref = H @ P @ H.T + R
    K_ref = P @ H.T @ np.linalg.inv(S_ref)
    np.testing.assert_allclose(dx, K_ref @ nu, rtol=1e-10)
    np.testing.assert_allclose(Pn, P - K_ref @ S_ref @ K_ref.T, rtol=1e-9, atol=1e-9)  # optimal-gain form
    assert nis == pytest.approx(nu @ np.linalg.solve(S_ref, nu), rel=1e-12)
    assert logdet == pytest.approx(np.linalg.slogdet(S_ref)[1], rel=1e-12)


@pytest.mark.parametrize("earth_rate", [False, True])
def test_constant_rate_is_integrated_exactly(earth_rate):
    frame = NavFrame(LAT, LON, H, earth_rate=earth_rate)
    R0 = so3.euler_to_matrix(np.array([0.1, -0.2, 0.7]))
    w = np.array([0.3, -0.5, 1.1])
    dt = np.full(500, 0.01)
    block = strapdown(_state(R0), np.tile(w, (500, 1)), np.zeros((500, 3)), dt, frame)
    t = np.cumsum(dt)
    closed = so3.exp(-frame.omega_ie * t[:, None]) @ R0 @ so3.exp(w * t[:, None])
    assert np.max(so3_angle(block.R, closed)) < 1e-12


def _coning(t, rate, beta):
    """C(t) = Rz(W t) Rx(beta) Rz(-W t), whose body rate is W [-sin(W t) sin b, cos(W t) sin b, cos b - 1]."""
    z = so3.euler_to_matrix(np.column_stack([0 * t, 0 * t, rate * t]))
    return z @ so3.euler_to_matrix(np.array([beta, 0.0, 0.0])) @ np.swapaxes(z, 1, 2)


def test_coning_error_is_second_order_in_the_step():
    frame = NavFrame(LAT, LON, H, earth_rate=False)
    rate, beta = 2 * np.pi, 0.1
    errors = []
    for dt in (0.01, 0.005):
        t = dt * np.arange(1, int(round(10 / dt)) + 1)
        tm = t - 0.5 * dt  # the interval's middle stands for its mean rate
        s = np.sin(beta)
        w = rate * np.column_stack(
            [-np.sin(rate * tm) * s, np.cos(rate * tm) * s, np.full(t.shape, np.cos(beta) - 1)]
        )
        block = strapdown(_state(_coning(np.zeros(1), rate, beta)[0]), w, np.zeros_like(w), dt, frame)
        errors.append(np.max(so3_angle(block.R, _coning(t, rate, beta))))
    # the mid-interval rate is second-order: 10 s of 1 Hz coning at 0.1 rad drift < 2e-4 rad at 100 Hz,
    # and halving the step divides the error by 4 (within 10%)
    assert errors[0] < 2e-4
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)


def test_stationary_imu_stays_put():
    frame = NavFrame(LAT, LON, H)
    R = so3.euler_to_matrix(np.array([0.02, -0.03, 1.2]))
    n = 6000  # 60 s at 100 Hz
    gyro = np.tile(R.T @ frame.omega_ie, (n, 1))
    accel = np.tile(-R.T @ frame.gravity(np.zeros(3)), (n, 1))
    block = strapdown(_state(R), gyro, accel, 0.01, frame)
    assert np.max(np.abs(block.p)) < 1e-6 and np.max(np.abs(block.v)) < 1e-7
    assert np.max(so3_angle(block.R, R)) < 1e-10
    # leaving out the Earth's rate the same readings turn the attitude at that rate: 60 s * 7.3e-5 rad/s
    drift = strapdown(_state(R), gyro, accel, 0.01, NavFrame(LAT, LON, H, earth_rate=False))
    assert so3_angle(drift.R[-1], R) == pytest.approx(60 * wgs84.OMEGA_E, rel=1e-6)


def test_constant_acceleration_follows_the_parabola():
    frame = NavFrame(LAT, LON, H, earth_rate=False)
    R = so3.euler_to_matrix(np.array([0.0, 0.05, 0.4]))
    a, v0 = np.array([0.5, -0.2, 0.05]), np.array([1.0, 2.0, 0.0])
    dt, n = 0.005, 2000
    t = dt * np.arange(1, n + 1)
    p_true = v0 * t[:, None] + 0.5 * a * t[:, None] ** 2
    # the accelerometer reads a - g at the middle of each interval, where the truth is
    mid = v0 * (t - dt / 2)[:, None] + 0.5 * a * (t - dt / 2)[:, None] ** 2
    accel = (a - frame.gravity(mid)) @ R
    block = strapdown(_state(R, v0), np.zeros((n, 3)), accel, dt, frame)
    assert np.max(np.linalg.norm(block.p - p_true, axis=1)) < 1e-6
    np.testing.assert_allclose(block.v[-1], v0 + a * t[-1], atol=1e-7)


def test_strapdown_rejects_bad_input():
    frame = NavFrame(LAT, LON, H)
    with pytest.raises(InputError, match="accel"):
        strapdown(_state(), np.zeros((3, 3)), np.zeros((2, 3)), 0.01, frame)
    with pytest.raises(InputError, match="dt"):
        strapdown(_state(), np.zeros((3, 3)), np.zeros((3, 3)), -0.01, frame)
    with pytest.raises(InputError, match="rotation"):
        NavState(np.zeros(3), np.zeros(3), 2 * np.eye(3))
