"""The EKF: equal to filterpy's KF and EKF, consistent (NEES, NIS) on a mildly nonlinear model, gating."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2, multivariate_normal

from conftest import reference
from locmap.errors import InputError
from locmap.estimation import ekf
from locmap.estimation.gaussian import Gaussian
from locmap.geometry.angles import wrap
from test_nonlinear_jacobians import RangeBearing, Unicycle


def random_linear_system(rng, n=4, m=2, k=2):
    F = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    H = rng.standard_normal((k, n))
    A = rng.standard_normal((n, n))
    Q = 0.01 * A @ A.T + 1e-3 * np.eye(n)
    C = rng.standard_normal((k, k))
    R = 0.1 * C @ C.T + 0.05 * np.eye(k)
    return F, B, H, Q, R


def test_ekf_on_a_linear_system_equals_filterpys_kalman_filter():
    kalman = reference("filterpy.kalman")
    rng = np.random.default_rng(1)
    for _ in range(3):
        F, B, H, Q, R = random_linear_system(rng)
        U = np.diag([0.2, 0.05])
        model = ekf.FunctionModel(
            f=lambda x, u, F=F, B=B: F @ x + B @ u, F=F, G=B, h=lambda x, H=H: H @ x, H=H
        )
        kf = kalman.KalmanFilter(dim_x=4, dim_z=2, dim_u=2)
        kf.F, kf.B, kf.H, kf.R = F, B, H, R
        kf.Q = Q + B @ U @ B.T  # the same total process noise, given in input and state space
        x0, P0 = rng.standard_normal(4), np.diag(rng.uniform(0.5, 2.0, 4))
        kf.x, kf.P = x0.copy(), P0.copy()
        belief = Gaussian(x0, P0)
        for _ in range(8):
            u, z = rng.standard_normal(2), rng.standard_normal(2)
            belief = ekf.predict(belief, model, u, u_cov=U, Q=Q)
            kf.predict(u=u)
            np.testing.assert_allclose(belief.mean, kf.x, rtol=0, atol=1e-9)
            np.testing.assert_allclose(belief.cov, kf.P, rtol=0, atol=1e-9)
            belief, info = ekf.update(belief, z, model, R)
            kf.update(z)
            np.testing.assert_allclose(belief.mean, kf.x, rtol=0, atol=1e-9)
            np.testing.assert_allclose(belief.cov, kf.P, rtol=0, atol=1e-9)
            np.testing.assert_allclose(info.innovation, kf.y, atol=1e-9)
            np.testing.assert_allclose(info.S, kf.S, atol=1e-9)
            np.testing.assert_allclose(info.K, kf.K, atol=1e-9)
            np.testing.assert_allclose(info.log_likelihood, kf.log_likelihood, atol=1e-9)


def test_ekf_equals_filterpys_ekf_on_range_bearing():
    kalman = reference("filterpy.kalman")
    motion, U = Unicycle(dt=0.5), np.diag([0.1, 0.05]) ** 2
    landmarks = [RangeBearing([5.0, 2.0]), RangeBearing([1.0, 6.0]), RangeBearing([-3.0, 1.0])]
    R = np.diag([0.2, np.deg2rad(3.0)]) ** 2
    rng = np.random.default_rng(2)

    class UnicycleEKF(kalman.ExtendedKalmanFilter):
        def predict_x(self, u=0):
            self.x = motion.f(self.x[:, 0], u)[:, None]

    ref = UnicycleEKF(dim_x=3, dim_z=2)
    x0, P0 = np.array([0.0, 0.0, 0.3]), np.diag([0.1, 0.1, 0.02])
    ref.x, ref.P = x0[:, None].copy(), P0.copy()
    belief = Gaussian(x0, P0)
    for step in range(12):
        u = np.array([1.0, 0.3]) + 0.05 * rng.standard_normal(2)
        F, G = motion.jacobians(ref.x[:, 0], u)
        ref.F, ref.Q = F, G @ U @ G.T
        ref.predict(u)
        belief = ekf.predict(belief, motion, u, u_cov=U)
        sensor = landmarks[step % 3]
        z = sensor.h(belief.mean) + rng.multivariate_normal(np.zeros(2), R)
        ref.update(
            z[:, None],
            lambda x, s=sensor: s.jacobian(x[:, 0]),
            lambda x, s=sensor: s.h(x[:, 0])[:, None],
            R=R,
            residual=lambda a, b: np.array([[a[0, 0] - b[0, 0]], [wrap(a[1, 0] - b[1, 0])]]),
        )
        belief, info = ekf.update(belief, z, sensor, R)
        assert info.accepted
        np.testing.assert_allclose(belief.mean, ref.x[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(belief.cov, ref.P, rtol=0, atol=1e-9)
    assert abs(belief.mean[2]) < np.pi  # headings stayed inside the wrap, so no normalization differs


def test_finite_difference_fallback_matches_analytic_jacobians():
    class NoJacobians:
        def __init__(self, model):
            self.model = model

        def f(self, x, u):
            return self.model.f(x, u)

        def h(self, x):
            return self.model.h(x)

        def residual(self, z, zhat):
            return self.model.residual(z, zhat)

    motion, sensor = Unicycle(), RangeBearing([3.0, -1.0])
    belief = Gaussian(np.array([0.5, 0.2, -0.4]), np.diag([0.2, 0.1, 0.05]))
    U, R = np.diag([0.04, 0.01]), np.diag([0.01, 0.002])
    u, z = np.array([2.0, 0.5]), np.array([2.7, -0.2])
    a = ekf.predict(belief, motion, u, u_cov=U)
    b = ekf.predict(belief, NoJacobians(motion), u, u_cov=U)
    np.testing.assert_allclose(b.cov, a.cov, atol=1e-9)
    a, _ = ekf.update(a, z, sensor, R)
    b, _ = ekf.update(b, z, NoJacobians(sensor), R)
    np.testing.assert_allclose(b.mean, a.mean, atol=1e-8)
    np.testing.assert_allclose(b.cov, a.cov, atol=1e-9)
    # FunctionModel without Jacobians differentiates numerically too
    fm = ekf.FunctionModel(f=motion.f, h=sensor.h, residual=sensor.residual)
    c = ekf.predict(belief, fm, u, u_cov=U)
    np.testing.assert_allclose(c.cov, ekf.predict(belief, motion, u, u_cov=U).cov, atol=1e-9)


def test_monte_carlo_nees_and_nis_inside_chi_square_bounds():
    """200 seeded runs of 20 steps; average NEES (3 dof) and NIS (2 dof) per step against 95 % bounds."""
    runs, steps = 200, 20
    motion, U = Unicycle(dt=0.2), np.diag([0.05, 0.02]) ** 2
    sensors = [RangeBearing([4.0, 4.0]), RangeBearing([-2.0, 3.0])]
    R = np.diag([0.05, np.deg2rad(1.0)]) ** 2
    P0 = np.diag([0.05, 0.05, 0.01]) ** 2
    rng = np.random.default_rng(3)
    nees, nis = np.zeros((runs, steps)), np.zeros((runs, steps))
    for r in range(runs):
        x = np.array([0.0, 0.0, 0.5]) + rng.multivariate_normal(np.zeros(3), P0)
        belief = Gaussian(np.array([0.0, 0.0, 0.5]), P0)
        for k in range(steps):
            u = np.array([1.0, 0.4])
            x = motion.f(x, u + rng.multivariate_normal(np.zeros(2), U))
            sensor = sensors[k % 2]
            z = sensor.h(x) + rng.multivariate_normal(np.zeros(2), R)
            belief = ekf.predict(belief, motion, u, u_cov=U)
            belief, info = ekf.update(belief, z, sensor, R)
            e = motion.normalize(x - belief.mean)
            nees[r, k] = e @ np.linalg.solve(belief.cov, e)
            nis[r, k] = info.nis
    for values, dof in ((nees, 3), (nis, 2)):
        lo, hi = chi2.ppf([0.025, 0.975], dof * runs) / runs
        avg = values.mean(axis=0)
        assert np.mean((avg >= lo) & (avg <= hi)) >= 0.85, (dof, avg)
        # the average over steps varies less than one step's average, so one step's bounds are conservative
        assert lo <= avg.mean() <= hi, (dof, avg.mean())


def test_gating_rejects_outliers_and_reports_diagnostics():
    sensor = RangeBearing([3.0, 4.0])
    prior = Gaussian(np.array([0.0, 0.0, 0.0]), np.diag([0.1, 0.1, 0.01]))
    R = np.diag([0.1, 0.01]) ** 2
    zhat = sensor.h(prior.mean)
    H = sensor.jacobian(prior.mean)
    S = H @ prior.cov @ H.T + R
    for offset in ([0.2, 0.02], [3.0, 0.5]):
        z = zhat + np.array(offset)
        post, info = ekf.update(prior, z, sensor, R, gate=0.99)
        nu = np.array(offset)
        expected_nis = nu @ np.linalg.solve(S, nu)
        np.testing.assert_allclose(info.nis, expected_nis, rtol=1e-10)
        np.testing.assert_allclose(info.S, S, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(
            info.log_likelihood, multivariate_normal(np.zeros(2), S).logpdf(nu), rtol=1e-10
        )
        assert info.accepted == (expected_nis <= chi2.ppf(0.99, 2))
        if info.accepted:
            assert not np.allclose(post.mean, prior.mean)
        else:
            assert post is prior
    # the two offsets above straddle the gate: one accepted, one rejected
    accepted = [
        ekf.update(prior, zhat + np.array(o), sensor, R, gate=0.99)[1].accepted
        for o in ([0.2, 0.02], [3, 0.5])
    ]
    assert accepted == [True, False]


def test_update_batch_equals_sequential_updates_on_a_linear_model():
    kalman = reference("filterpy.kalman")
    rng = np.random.default_rng(4)
    F, B, H, Q, R = random_linear_system(rng, n=4, k=2)
    H2 = rng.standard_normal((1, 4))
    R2 = np.array([[0.3]])
    m1 = ekf.FunctionModel(h=lambda x: H @ x, H=H)
    m2 = ekf.FunctionModel(h=lambda x: H2 @ x, H=H2)
    prior = Gaussian(rng.standard_normal(4), np.diag([1.0, 2.0, 0.5, 1.5]))
    z1, z2 = rng.standard_normal(2), rng.standard_normal(1)
    batch, info = ekf.update_batch(prior, [z1, z2], [m1, m2], [R, R2])
    seq, _ = ekf.update(prior, z1, m1, R)
    seq, _ = ekf.update(seq, z2, m2, R2)
    np.testing.assert_allclose(batch.mean, seq.mean, atol=1e-10)
    np.testing.assert_allclose(batch.cov, seq.cov, atol=1e-10)
    kf = kalman.KalmanFilter(dim_x=4, dim_z=3)
    kf.x, kf.P = prior.mean.copy(), prior.cov.copy()
    kf.update(
        np.concatenate([z1, z2]),
        R=np.block([[R, np.zeros((2, 1))], [np.zeros((1, 2)), R2]]),
        H=np.vstack([H, H2]),
    )
    np.testing.assert_allclose(batch.mean, kf.x, atol=1e-10)
    np.testing.assert_allclose(info.nis, float(kf.y @ kf.SI @ kf.y), rtol=1e-10)
    assert info.innovation.shape == (3,)


def test_angles_are_wrapped_in_the_innovation_and_the_state():
    sensor = RangeBearing([-5.0, 0.0])  # seen at bearing +-pi from the origin
    prior = Gaussian(np.array([0.0, 0.0, 0.0]), np.diag([0.01, 0.01, 0.05]))
    R = np.diag([0.1, 0.05]) ** 2
    z = np.array([5.0, wrap(np.pi + 0.01)])  # -pi + 0.01, just across the wrap from h = -pi
    post, info = ekf.update(prior, z, sensor, R)
    np.testing.assert_allclose(info.innovation, [0.0, 0.01], atol=1e-12)
    motion = Unicycle(dt=1.0)
    near_pi = Gaussian(np.array([0.0, 0.0, np.pi - 0.01]), np.diag([0.01, 0.01, 0.01]))
    pred = ekf.predict(near_pi, motion, np.array([0.0, 0.05]), u_cov=np.eye(2) * 1e-4)
    np.testing.assert_allclose(pred.mean[2], -np.pi + 0.04, atol=1e-12)
    # a correction that pushes the heading across pi comes back wrapped to [-pi, pi)
    sensor_h = ekf.FunctionModel(h=lambda x: x[2:], H=np.array([[0.0, 0.0, 1.0]]), normalize=motion.normalize)
    post, _ = ekf.update(near_pi, np.array([np.pi + 0.2]), sensor_h, np.array([[1e-6]]))
    assert -np.pi <= post.mean[2] < np.pi
    np.testing.assert_allclose(wrap(post.mean[2] - (np.pi + 0.2)), 0.0, atol=1e-3)


def test_user_mistakes_raise_input_errors():
    motion, sensor = Unicycle(), RangeBearing([1.0, 2.0])
    b = Gaussian(np.zeros(3), np.eye(3))
    with pytest.raises(InputError, match=r"z must have shape \(2,\)"):
        ekf.update(b, np.zeros(3), sensor, np.eye(2))
    with pytest.raises(InputError, match=r"R must have shape \(2, 2\)"):
        ekf.update(b, np.zeros(2), sensor, np.eye(3))
    with pytest.raises(InputError, match="u_cov needs the input u"):
        ekf.predict(b, motion, None, u_cov=np.eye(2))
    with pytest.raises(InputError, match=r"Q must have shape \(3, 3\)"):
        ekf.predict(b, motion, np.zeros(2), Q=np.eye(2))
    with pytest.raises(InputError, match=r"u_cov must have shape \(2, 2\)"):
        ekf.predict(b, motion, np.zeros(2), u_cov=np.eye(3))
    with pytest.raises(InputError, match="no measurement function"):
        ekf.update(b, np.zeros(2), ekf.FunctionModel(f=motion.f), np.eye(2))
    with pytest.raises(InputError, match="not positive definite"):
        ekf.update(Gaussian(np.zeros(3), np.zeros((3, 3))), np.zeros(2), sensor, np.zeros((2, 2)))
    with pytest.raises(InputError, match="innovation is not finite"):
        ekf.update(b, np.array([np.nan, 0.0]), sensor, np.eye(2))
    with pytest.raises(InputError, match="one length"):
        ekf.update_batch(b, [np.zeros(2)], [sensor, sensor], [np.eye(2)])
