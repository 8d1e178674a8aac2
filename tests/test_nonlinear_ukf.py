"""The UKF: exact on linear models (equal to filterpy's KF), equal to filterpy's UKF, angle-aware means."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2, multivariate_normal

from conftest import reference
from locmap.errors import InputError
from locmap.estimation import ekf, ukf
from locmap.estimation.gaussian import Gaussian
from locmap.geometry.angles import wrap
from test_nonlinear_ekf import random_linear_system
from test_nonlinear_jacobians import RangeBearing, Unicycle


class Linear:
    """x' = F x + B u, z = H x, vectorized over leading axes of x (and u)."""

    def __init__(self, F, B, H):
        self.F, self.B, self.H = F, B, H

    def f(self, x, u):
        return x @ self.F.T + u @ self.B.T

    def h(self, x):
        return x @ self.H.T


def test_ukf_on_a_linear_system_equals_filterpys_kalman_filter():
    kalman = reference("filterpy.kalman")
    rng = np.random.default_rng(5)
    for params in (ukf.SigmaParams(), ukf.SigmaParams(alpha=0.5, beta=2.0, kappa=1.0)):
        F, B, H, Q, R = random_linear_system(rng)
        U = np.diag([0.3, 0.1])
        model = Linear(F, B, H)
        for u_cov, Q_total in ((None, Q), (U, Q + B @ U @ B.T)):
            kf = kalman.KalmanFilter(dim_x=4, dim_z=2, dim_u=2)
            kf.F, kf.B, kf.H, kf.R, kf.Q = F, B, H, R, Q_total
            x0, P0 = rng.standard_normal(4), np.diag(rng.uniform(0.5, 2.0, 4))
            kf.x, kf.P = x0.copy(), P0.copy()
            belief = Gaussian(x0, P0)
            for _ in range(6):
                u, z = rng.standard_normal(2), rng.standard_normal(2)
                belief = ukf.predict(belief, model, u, u_cov=u_cov, Q=Q, params=params)
                kf.predict(u=u)
                np.testing.assert_allclose(belief.mean, kf.x, rtol=0, atol=1e-9)
                np.testing.assert_allclose(belief.cov, kf.P, rtol=0, atol=1e-9)
                belief, info = ukf.update(belief, z, model, R, params=params)
                kf.update(z)
                np.testing.assert_allclose(belief.mean, kf.x, rtol=0, atol=1e-9)
                np.testing.assert_allclose(belief.cov, kf.P, rtol=0, atol=1e-9)
                np.testing.assert_allclose(info.S, kf.S, atol=1e-9)
                np.testing.assert_allclose(info.log_likelihood, kf.log_likelihood, atol=1e-9)


def test_ukf_equals_filterpys_ukf_with_the_same_sigma_points():
    kalman = reference("filterpy.kalman")
    motion, sensors = Unicycle(dt=0.5), [RangeBearing([5.0, 2.0]), RangeBearing([0.0, 6.0])]
    Q = np.diag([0.02, 0.02, 0.01]) ** 2
    R = np.diag([0.2, np.deg2rad(3.0)]) ** 2
    params = ukf.SigmaParams(alpha=0.3, beta=2.0, kappa=0.5)
    points = kalman.MerweScaledSigmaPoints(3, alpha=params.alpha, beta=params.beta, kappa=params.kappa)
    ref = kalman.UnscentedKalmanFilter(
        dim_x=3,
        dim_z=2,
        dt=0.5,
        hx=None,
        fx=lambda x, dt, u: motion.f(x, u),
        points=points,
        residual_z=sensors[0].residual,
    )
    x0, P0 = np.array([0.0, 0.0, 0.3]), np.diag([0.1, 0.1, 0.02])
    ref.x, ref.P, ref.Q = x0.copy(), P0.copy(), Q
    belief = Gaussian(x0, P0)
    rng = np.random.default_rng(6)
    for step in range(10):
        u = np.array([1.0, 0.3]) + 0.05 * rng.standard_normal(2)
        ref.predict(u=u)
        belief = ukf.predict(belief, motion, u, Q=Q, params=params)
        np.testing.assert_allclose(belief.mean, ref.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(belief.cov, ref.P, rtol=0, atol=1e-9)
        sensor = sensors[step % 2]
        z = sensor.h(belief.mean) + rng.multivariate_normal(np.zeros(2), R)
        ref.update(z, R=R, hx=sensor.h)
        belief, _ = ukf.update(belief, z, sensor, R, params=params)
        np.testing.assert_allclose(belief.mean, ref.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(belief.cov, ref.P, rtol=0, atol=1e-9)


def test_input_noise_is_propagated_exactly_where_f_is_linear_in_it():
    """With the heading known, x' is linear in v: the augmented UT gives G U G^T exactly."""
    motion = Unicycle(dt=0.5)
    x, u = np.array([1.0, 2.0, 0.7]), np.array([2.0, 0.1])
    P = np.diag([1e-14, 1e-14, 1e-14])
    U = np.diag([0.04, 1e-14])
    pred = ukf.predict(Gaussian(x, P), motion, u, u_cov=U)
    _, G = motion.jacobians(x, u)
    np.testing.assert_allclose(pred.mean, motion.f(x, u), atol=1e-12)
    np.testing.assert_allclose(pred.cov, G @ U @ G.T + P, atol=1e-12)


def test_ukf_mean_captures_the_heading_uncertainty_the_ekf_misses():
    """x' = x + v cos(th) with th ~ N(th0, s^2): E[x'] = x + v cos(th0) exp(-s^2 / 2)."""
    motion = Unicycle(dt=1.0)
    s, th0, v = 0.2, 0.4, 3.0
    belief = Gaussian(np.array([0.0, 0.0, th0]), np.diag([1e-12, 1e-12, s * s]))
    u = np.array([v, 0.0])
    exact = v * np.cos(th0) * np.exp(-0.5 * s * s)
    u_mean = ukf.predict(belief, motion, u).mean[0]
    e_mean = ekf.predict(belief, motion, u).mean[0]
    assert abs(u_mean - exact) < 1e-4  # the sigma points at +-sqrt(3) s match the series to s^4
    assert abs(e_mean - exact) > 0.05


def test_headings_are_averaged_on_the_circle():
    class Still(Unicycle):
        def f(self, x, u):
            return self.normalize(x)

    P = np.diag([0.01, 0.01, 0.05]) ** 2
    for heading in (np.pi - 0.01, -np.pi + 0.02):
        prior = Gaussian(np.array([1.0, 2.0, heading]), P)
        pred = ukf.predict(prior, Still(), np.zeros(2))
        np.testing.assert_allclose(pred.mean, prior.mean, atol=1e-12)
        np.testing.assert_allclose(pred.cov, P, atol=1e-15)
    # a bearing of +-pi: the predicted measurement and innovation are wrapped, and match the EKF
    sensor = RangeBearing([-5.0, 0.0])
    prior = Gaussian(np.array([0.0, 0.0, 0.0]), np.diag([1e-3, 1e-3, 1e-4]) ** 2)
    R = np.diag([0.1, 0.02]) ** 2
    z = np.array([5.01, wrap(np.pi + 0.01)])
    post_u, info_u = ukf.update(prior, z, sensor, R)
    post_e, info_e = ekf.update(prior, z, sensor, R)
    np.testing.assert_allclose(info_u.innovation, info_e.innovation, atol=1e-6)
    np.testing.assert_allclose(post_u.mean, post_e.mean, atol=1e-7)
    np.testing.assert_allclose(post_u.cov, post_e.cov, rtol=1e-4, atol=1e-14)


def test_gating_and_diagnostics():
    sensor = RangeBearing([3.0, 4.0])
    prior = Gaussian(np.array([0.0, 0.0, 0.0]), np.diag([0.1, 0.1, 0.01]))
    R = np.diag([0.1, 0.01]) ** 2
    zhat = sensor.h(prior.mean)
    results = []
    for offset in ([0.2, 0.02], [3.0, 0.5]):
        post, info = ukf.update(prior, zhat + np.array(offset), sensor, R, gate=0.99)
        np.testing.assert_allclose(info.nis, info.innovation @ np.linalg.solve(info.S, info.innovation))
        np.testing.assert_allclose(
            info.log_likelihood, multivariate_normal(np.zeros(2), info.S).logpdf(info.innovation), rtol=1e-10
        )
        assert info.accepted == (info.nis <= chi2.ppf(0.99, 2))
        assert (post is prior) == (not info.accepted)
        results.append(info.accepted)
    assert results == [True, False]


def test_plain_functions_through_function_model():
    motion, sensor = Unicycle(), RangeBearing([2.0, 3.0])
    scalar_f = lambda x, u: motion.f(x, u)  # called one state at a time by the adapter
    scalar_h = lambda x: np.array(
        [np.hypot(2.0 - x[0], 3.0 - x[1]), np.arctan2(3.0 - x[1], 2.0 - x[0]) - x[2]]
    )
    fm = ekf.FunctionModel(f=scalar_f, h=scalar_h, residual=sensor.residual, normalize=motion.normalize)
    prior = Gaussian(np.array([0.1, 0.2, 0.3]), np.diag([0.05, 0.05, 0.02]))
    u, R, z = np.array([1.0, 0.2]), np.diag([0.05, 0.02]) ** 2, np.array([3.3, 0.7])
    a = ukf.update(ukf.predict(prior, motion, u, u_cov=np.eye(2) * 0.01), z, sensor, R)[0]
    b = ukf.update(ukf.predict(prior, fm, u, u_cov=np.eye(2) * 0.01), z, fm, R)[0]
    np.testing.assert_allclose(b.mean, a.mean, atol=1e-12)
    np.testing.assert_allclose(b.cov, a.cov, atol=1e-12)


def test_user_mistakes_raise_input_errors():
    sensor = RangeBearing([1.0, 2.0])
    with pytest.raises(InputError, match="not positive definite"):
        ukf.update(Gaussian(np.zeros(3), -np.eye(3)), np.zeros(2), sensor, np.eye(2))
    with pytest.raises(InputError, match="kappa"):
        ukf.predict(
            Gaussian(np.zeros(3), np.eye(3)), Unicycle(), np.zeros(2), params=ukf.SigmaParams(kappa=-3.0)
        )
    with pytest.raises(InputError, match=r"R must have shape \(2, 2\)"):
        ukf.update(Gaussian(np.zeros(3), np.eye(3)), np.zeros(2), sensor, np.eye(3))
    with pytest.raises(InputError, match="shape"):
        ukf.update(Gaussian(np.zeros(3), np.eye(3)), np.zeros(3), sensor, np.eye(3))
    with pytest.raises(InputError, match="u_cov needs the input u"):
        ukf.predict(Gaussian(np.zeros(3), np.eye(3)), Unicycle(), None, u_cov=np.eye(2))
