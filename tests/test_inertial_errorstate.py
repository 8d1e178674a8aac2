"""The 15-state error model and the measurement Jacobians against finite differences of the mechanization
and of the measurement functions; alignment against constructed static readings."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.geometry import so3
from locmap.inertial import (
    NavFrame,
    NavState,
    course_at,
    course_over_ground,
    heading_from_yaw,
    level,
    static_alignment,
    stationary,
    strapdown,
)
from locmap.inertial import errorstate as es

FRAME = NavFrame(np.radians(45.5), np.radians(-73.4), 25.0)
RNG = np.random.default_rng(7)
STATE = NavState(np.array([3.0, -2.0, 1.0]), np.array([1.5, -0.7, 0.2]), so3.exp(np.array([0.2, -0.1, 0.9])))
BA, BG = np.array([0.03, -0.02, 0.05]), np.array([1e-3, -2e-3, 5e-4])
GYRO, ACCEL = np.array([0.05, -0.2, 0.4]), np.array([0.6, 0.3, 9.9])


def _error(truth, nominal):
    (s, ba, bg), (sh, bah, bgh) = truth, nominal
    return np.concatenate([s.p - sh.p, s.v - sh.v, so3.log(s.R @ sh.R.T), ba - bah, bg - bgh])


def _step(state, ba, bg, dt):
    block = strapdown(state, (GYRO - bg)[None], (ACCEL - ba)[None], dt, FRAME)
    return NavState(block.p[0], block.v[0], block.R[0]), ba, bg


def test_transition_matches_finite_differences_of_the_mechanization():
    dt, eps = 0.01, 1e-6
    nominal = _step(STATE, BA, BG, dt)
    block = strapdown(STATE, (GYRO - BG)[None], (ACCEL - BA)[None], dt, FRAME)
    mid = so3.exp(0.5 * (GYRO - BG) * dt) @ STATE.R
    F = es.error_dynamics(mid, block.f_nav[0], FRAME.omega_ie)
    Phi, _ = es.discretize(F, es.noise_input(mid), np.eye(12), dt)
    numeric = np.empty((15, 15))
    for j in range(15):
        dx = np.zeros(15)
        dx[j] = eps
        numeric[:, j] = _error(_step(*es.inject(STATE, BA, BG, dx), dt), nominal) / eps
    # Phi = I + F dt + (F dt)^2 / 2 leaves third-order terms, ~ |f| dt^3 = 1e-5
    np.testing.assert_allclose(Phi, numeric, atol=2e-5)
    # and the model is not trivially right: the attitude-to-velocity block is -[C f x] dt, order 0.1
    assert np.max(np.abs(Phi[es.V, es.PHI])) > 0.05


def test_gauss_markov_bias_decays():
    F = es.error_dynamics(np.eye(3), np.zeros(3), np.zeros(3), tau_a=100.0, tau_g=50.0)
    Phi, Qd = es.discretize(F, es.noise_input(np.eye(3)), np.eye(12), 1.0)
    assert Phi[9, 9] == pytest.approx(np.exp(-1 / 100.0), abs=1e-6)
    assert Phi[12, 12] == pytest.approx(np.exp(-1 / 50.0), abs=1e-5)
    assert np.all(np.linalg.eigvalsh(Qd) > 0)


def _numeric_jacobian(h, eps=1e-7):
    base = h(np.zeros(15))
    return np.column_stack([(h(eps * np.eye(15)[j]) - base) / eps for j in range(15)])


def test_measurement_jacobians_match_finite_differences():
    lever = np.array([0.4, -0.2, 1.1])
    R_bv = so3.exp(np.array([0.0, 0.0, np.pi / 2]))

    def perturbed(dx):
        return es.inject(STATE, BA, BG, dx)

    cases = {
        "position": (lambda dx: es.position(perturbed(dx)[0], lever)[0], es.position(STATE, lever)[1]),
        "velocity": (
            lambda dx: es.velocity(perturbed(dx)[0], lever, GYRO - perturbed(dx)[2])[0],
            es.velocity(STATE, lever, GYRO - BG)[1],
        ),
        "nhc": (lambda dx: es.body_velocity(perturbed(dx)[0], R_bv)[0], es.body_velocity(STATE, R_bv)[1]),
    }
    for name, (h, H) in cases.items():
        np.testing.assert_allclose(H, _numeric_jacobian(h), atol=1e-6, err_msg=name)


def test_static_alignment_recovers_attitude_and_gyro_bias():
    R = level(np.array([0.05, -0.03, -1.0]), yaw=0.8, forward=(0.0, -1.0, 0.0))  # a z-down, y-back IMU
    bias = np.array([2e-3, -1e-3, 5e-4])
    n = 400
    gyro = R.T @ FRAME.omega_ie + bias + 1e-4 * RNG.standard_normal((n, 3))
    accel = -R.T @ FRAME.gravity(np.zeros(3)) + 1e-3 * RNG.standard_normal((n, 3))
    a = static_alignment(gyro, accel, 0.8, FRAME, forward=(0.0, -1.0, 0.0))
    # leveling error ~ accel noise / (g sqrt(n)) = 5e-6 rad; yaw given exactly
    assert np.linalg.norm(so3.log(a.R @ R.T)) < 3e-5
    np.testing.assert_allclose(a.bg, bias, atol=2e-5)
    assert a.gravity == pytest.approx(9.8066, abs=1e-3)
    # the forward axis points along yaw in ENU, and up comes out up
    fwd = a.R @ np.array([0.0, -1.0, 0.0])
    assert np.arctan2(fwd[1], fwd[0]) == pytest.approx(0.8, abs=1e-3)
    with pytest.raises(InputError, match="forward"):
        level(np.array([0.0, 0.0, 1.0]), 0.0, forward=(0.0, 0.0, 2.0))


def test_course_at_reads_a_noisy_straight_track():
    t = np.arange(0.0, 10.0, 0.05)
    heading = np.radians(30.0)
    xy = 0.5 * t[:, None] * [np.cos(heading), np.sin(heading)] + 0.01 * RNG.standard_normal((t.size, 2))
    # 1.5 m of travel in 3 s against 1 cm of noise: within 1 deg
    assert course_at(t, xy, 5.0) == pytest.approx(heading, abs=np.radians(1.0))
    with pytest.raises(InputError, match="window"):
        course_at(t, xy, 9.5)
    with pytest.raises(InputError, match="moves"):
        course_at(t, np.zeros_like(xy), 5.0)


def test_course_at_derotated_by_the_gyro_turn_reads_a_curved_track():
    # straight for 12 s, then turning at 0.15 rad/s (1.5 rad by 22 s), at 0.5 m/s, fixes with 0.3 m noise
    yaw = lambda t: 0.4 + 0.15 * np.clip(t - 12.0, 0.0, None)  # noqa: E731
    t_imu = np.arange(0.0, 30.0, 0.005)
    v = 0.5 * np.column_stack([np.cos(yaw(t_imu)), np.sin(yaw(t_imu))])
    track = np.cumsum(v * 0.005, axis=0)
    t = t_imu[::10]
    xy = track[::10] + 0.3 * RNG.standard_normal((t.size, 2))
    turned = yaw(t_imu) - yaw(0.0) + 1e-3 * RNG.standard_normal(t_imu.size)  # the gyro's integral
    # over 2-22 s the chord points between the two legs, ~20 deg off the course at 12 s; rotated back
    # by the turn each step points along the course at 12 s: within 2 deg
    plain = course_at(t, xy, 12.0, window=20.0)
    got = course_at(t, xy, 12.0, window=20.0, turn=(t_imu, turned))
    assert abs(plain - yaw(12.0)) > np.radians(10.0)
    assert got == pytest.approx(yaw(12.0), abs=np.radians(2.0))


def test_course_and_heading_conventions():
    assert course_over_ground(np.array([0.0, 2.0, 0.1])) == pytest.approx(np.pi / 2)  # driving north
    assert heading_from_yaw(np.pi / 2) == pytest.approx(0.0)  # north is heading 0
    assert heading_from_yaw(0.0) == pytest.approx(np.pi / 2)  # east is heading 90 deg
    assert heading_from_yaw(heading_from_yaw(0.3)) == pytest.approx(0.3)


def test_stationary_detector_finds_the_stop():
    n = 1000
    moving = np.r_[np.ones(400), np.zeros(300), np.ones(300)].astype(bool)
    gyro = np.where(moving[:, None], 0.2, 0.0) + 1e-3 * RNG.standard_normal((n, 3))
    accel = np.array([0.0, 0.0, 9.81]) + np.where(moving[:, None], 0.5, 0.01) * RNG.standard_normal((n, 3))
    still = stationary(gyro, accel, window=50, gyro_tol=0.02, accel_tol=0.05)
    assert still[430:670].all() and not still[:370].any() and not still[730:].any()
