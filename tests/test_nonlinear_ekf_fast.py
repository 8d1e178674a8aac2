"""The EKF's fast update: the short form equals Joseph's, closed-form 1x1/2x2 paths equal the general one,
diagnostics against independent formulas and filterpy, and where Joseph's form is the one to take."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from conftest import reference
from locmap.errors import InputError
from locmap.estimation import ekf
from locmap.estimation.gaussian import Gaussian
from locmap.geometry.angles import wrap
from test_nonlinear_jacobians import RangeBearing, Unicycle


def random_case(rng, n, k):
    A = rng.standard_normal((n, n))
    P = A @ A.T / n + 0.1 * np.eye(n)
    H = rng.standard_normal((k, n))
    C = rng.standard_normal((k, k))
    R = 0.2 * C @ C.T / k + 0.05 * np.eye(k)
    return Gaussian(rng.standard_normal(n), P), H, R, rng.standard_normal(k)


def joseph_by_hand(prior, H, R, z):
    """The textbook update with np.linalg.inv and the Joseph covariance, written out independently."""
    x, P = prior.mean, prior.cov
    nu = z - H @ x
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    A = np.eye(len(x)) - K @ H
    return x + K @ nu, A @ P @ A.T + K @ R @ K.T, nu, S, K


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_short_form_equals_joseph_form_on_random_cases(k):
    rng = np.random.default_rng(10 + k)
    for n in range(3, 11):
        for _ in range(5):
            prior, H, R, z = random_case(rng, n, k)
            model = ekf.FunctionModel(h=lambda x, H=H: H @ x, H=H)
            short, info = ekf.update(prior, z, model, R)
            joseph, info_j = ekf.update(prior, z, model, R, form="joseph")
            x, P, nu, S, K = joseph_by_hand(prior, H, R, z)
            for post in (short, joseph):
                np.testing.assert_allclose(post.mean, x, rtol=0, atol=1e-12)
                np.testing.assert_allclose(post.cov, P, rtol=0, atol=1e-12)
            np.testing.assert_allclose(short.cov, short.cov.T, rtol=0, atol=1e-14)
            for i in (info, info_j):
                np.testing.assert_allclose(i.innovation, nu, atol=1e-12)
                np.testing.assert_allclose(i.S, S, atol=1e-12)
                np.testing.assert_allclose(i.K, K, atol=1e-12)
                np.testing.assert_allclose(i.nis, nu @ np.linalg.solve(S, nu), rtol=1e-10)
                np.testing.assert_allclose(
                    i.log_likelihood, multivariate_normal(np.zeros(k), S).logpdf(nu), rtol=1e-10
                )


@pytest.mark.parametrize("k", [1, 2, 3])
def test_update_equals_filterpys_kalman_update_for_each_path(k):
    """k = 1 and 2 take the closed forms, k = 3 the Cholesky path; filterpy inverts S with np.linalg.inv."""
    kalman = reference("filterpy.kalman")
    rng = np.random.default_rng(20 + k)
    prior, H, R, z = random_case(rng, 5, k)
    model = ekf.FunctionModel(h=lambda x: H @ x, H=H)
    kf = kalman.KalmanFilter(dim_x=5, dim_z=k)
    kf.x, kf.P, kf.H, kf.R = prior.mean.copy(), prior.cov.copy(), H, R
    kf.update(z)
    for form in ("short", "joseph"):
        post, info = ekf.update(prior, z, model, R, form=form)
        np.testing.assert_allclose(post.mean, kf.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(post.cov, kf.P, rtol=0, atol=1e-12)
        np.testing.assert_allclose(info.K, kf.K, rtol=0, atol=1e-12)
        np.testing.assert_allclose(info.log_likelihood, kf.log_likelihood, rtol=1e-10)


def test_joseph_form_equals_filterpys_ekf_on_range_bearing():
    kalman = reference("filterpy.kalman")
    motion, U = Unicycle(dt=0.5), np.diag([0.1, 0.05]) ** 2
    sensor, R = RangeBearing([5.0, 2.0]), np.diag([0.2, np.deg2rad(3.0)]) ** 2
    rng = np.random.default_rng(5)

    class UnicycleEKF(kalman.ExtendedKalmanFilter):
        def predict_x(self, u=0):
            self.x = motion.f(self.x[:, 0], u)[:, None]

    ref = UnicycleEKF(dim_x=3, dim_z=2)
    x0, P0 = np.array([0.0, 0.0, 0.3]), np.diag([0.1, 0.1, 0.02])
    ref.x, ref.P = x0[:, None].copy(), P0.copy()
    belief = Gaussian(x0, P0)
    for _ in range(10):
        u = np.array([1.0, 0.3]) + 0.05 * rng.standard_normal(2)
        F, G = motion.jacobians(ref.x[:, 0], u)
        ref.F, ref.Q = F, G @ U @ G.T
        ref.predict(u)
        belief = ekf.predict(belief, motion, u, u_cov=U)
        z = sensor.h(belief.mean) + rng.multivariate_normal(np.zeros(2), R)
        ref.update(
            z[:, None],
            lambda x: sensor.jacobian(x[:, 0]),
            lambda x: sensor.h(x[:, 0])[:, None],
            R=R,
            residual=lambda a, b: np.array([[a[0, 0] - b[0, 0]], [wrap(a[1, 0] - b[1, 0])]]),
        )
        belief, _ = ekf.update(belief, z, sensor, R, form="joseph")
        np.testing.assert_allclose(belief.mean, ref.x[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(belief.cov, ref.P, rtol=0, atol=1e-9)


def test_covariance_stays_symmetric_over_a_long_run():
    """Neither form forces symmetry; the rounding asymmetry must stay at the rounding level."""
    motion, U = Unicycle(dt=0.1), np.diag([0.05, 0.02]) ** 2
    sensors = [RangeBearing([4.0, 3.0]), RangeBearing([-2.0, 5.0])]
    R = np.diag([0.1, np.deg2rad(2.0)]) ** 2
    rng = np.random.default_rng(6)
    belief = Gaussian(np.array([0.0, 0.0, 0.1]), np.diag([0.01, 0.01, 0.001]))
    for step in range(2000):
        belief = ekf.predict(belief, motion, np.array([1.0, 0.2]), u_cov=U)
        sensor = sensors[step % 2]
        z = sensor.h(belief.mean) + rng.multivariate_normal(np.zeros(2), R)
        belief, _ = ekf.update(belief, z, sensor, R)
    P = belief.cov
    assert np.max(np.abs(P - P.T)) <= 1e-12 * np.max(np.abs(P))
    assert np.linalg.eigvalsh(P).min() > 0.0


def test_joseph_form_keeps_a_very_precise_measurement_right_where_the_short_form_cancels():
    """Prior variance 1e8, measurement variance 1e-10: the exact posterior variance is s r / (s + r).

    The short form computes s - s^2 / (s + r), where s + r rounds to s: it returns 0 (a singular
    covariance); Joseph's (1 - K)^2 s + K^2 r keeps the value.
    """
    s, r = 1e8, 1e-10
    prior = Gaussian(np.zeros(2), np.array([[s, 0.9e4], [0.9e4, 1.0]]))
    model = ekf.FunctionModel(h=lambda x: x[:1], H=np.array([[1.0, 0.0]]))
    exact = s * r / (s + r)
    short, _ = ekf.update(prior, np.array([0.0]), model, np.array([[r]]))
    joseph, _ = ekf.update(prior, np.array([0.0]), model, np.array([[r]]), form="joseph")
    np.testing.assert_allclose(joseph.cov[0, 0], exact, rtol=1e-6)
    assert abs(short.cov[0, 0] - exact) > 0.5 * exact


def test_gate_and_user_mistakes_on_the_fast_paths():
    rng = np.random.default_rng(7)
    for k in (1, 2, 3):
        prior, H, R, _ = random_case(rng, 4, k)
        model = ekf.FunctionModel(h=lambda x, H=H: H @ x, H=H)
        far = H @ prior.mean + 100.0
        post, info = ekf.update(prior, far, model, R, gate=0.99)
        assert not info.accepted and post is prior and info.nis > 100.0
        with pytest.raises(InputError, match="not positive definite"):
            ekf.update(Gaussian(np.zeros(4), np.zeros((4, 4))), far, model, -np.eye(k))
    with pytest.raises(InputError, match="form must be 'short' or 'joseph'"):
        ekf.update(prior, far, model, R, form="Joseph")
    with pytest.raises(InputError, match="measurement Jacobian H"):
        ekf.update(prior, far, ekf.FunctionModel(h=lambda x: H @ x, H=np.ones((3, 5))), R)


class _Lists:
    """Unicycle and range-bearing returning plain lists (f, F, G, h, H): the fast path's conversions."""

    def __init__(self):
        self.motion, self.sensor = Unicycle(), RangeBearing([4.0, 3.0])

    def f(self, x, u):
        return self.motion.f(x, u).tolist()

    def jacobians(self, x, u):
        return tuple(J.tolist() for J in self.motion.jacobians(x, u))

    def h(self, x):
        return self.sensor.h(x).tolist()

    def jacobian(self, x):
        return self.sensor.jacobian(x).tolist()

    def residual(self, z, zhat):
        return self.sensor.residual(z, zhat)


def test_lists_from_the_user_and_the_model_give_the_array_results():
    """Arrays pass without conversion, lists (and int arrays) are converted: the same belief either way,
    and against filterpy's ExtendedKalmanFilter on the same step."""
    kalman = reference("filterpy.kalman")
    motion, sensor, lists = Unicycle(), RangeBearing([4.0, 3.0]), _Lists()
    prior = Gaussian(np.array([0.5, -0.2, 0.3]), np.diag([0.02, 0.03, 0.01]))
    u, U = np.array([1.0, 0.2]), np.diag([0.05, 0.02]) ** 2
    z, R = np.array([5.0, 0.5]), np.diag([0.1, 0.03]) ** 2
    a = ekf.predict(prior, motion, u, u_cov=U)
    b = ekf.predict(prior, lists, u.tolist(), u_cov=U.tolist())
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.cov, b.cov)
    post_a, info_a = ekf.update(a, z, sensor, R)
    post_b, info_b = ekf.update(b, z.tolist(), lists, R.tolist())
    post_c, _ = ekf.update(a, np.array([5, 0]), sensor, R)  # an int array z
    post_d, _ = ekf.update(a, np.array([5.0, 0.0]), sensor, R)
    for got, want in ((post_b, post_a), (post_c, post_d)):
        np.testing.assert_array_equal(got.mean, want.mean)
        np.testing.assert_array_equal(got.cov, want.cov)
    np.testing.assert_array_equal(info_a.S, info_b.S)
    F, G = motion.jacobians(prior.mean, u)
    kf = kalman.ExtendedKalmanFilter(dim_x=3, dim_z=2)
    kf.x, kf.P, kf.F, kf.Q, kf.R = a.mean.copy(), a.cov.copy(), F, G @ U @ G.T, R
    kf.update(z, sensor.jacobian, sensor.h, residual=sensor.residual)
    np.testing.assert_allclose(post_a.mean, kf.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(post_a.cov, kf.P, rtol=0, atol=1e-12)


class _Fused:
    """A motion and a measurement model offering value and Jacobians in one call, counting its calls."""

    def __init__(self):
        self.motion, self.sensor, self.calls = Unicycle(), RangeBearing([4.0, 3.0]), []

    def f_and_jacobians(self, x, u):
        self.calls.append("f")
        return (self.motion.f(x, u), *self.motion.jacobians(x, u))

    def h_and_jacobian(self, x):
        self.calls.append("h")
        return self.sensor.h(x), self.sensor.jacobian(x)

    def residual(self, z, zhat):
        return self.sensor.residual(z, zhat)


def test_fused_model_calls_give_the_separate_calls_results():
    fused = _Fused()
    prior = Gaussian(np.array([0.5, -0.2, 3.1]), np.diag([0.02, 0.03, 0.01]))
    u, U = np.array([1.0, 0.2]), np.diag([0.05, 0.02]) ** 2
    z, R = np.array([5.0, -2.9]), np.diag([0.1, 0.03]) ** 2
    a = ekf.predict(prior, fused.motion, u, u_cov=U)
    b = ekf.predict(prior, fused, u, u_cov=U)
    post_a, info_a = ekf.update(a, z, fused.sensor, R)
    post_b, info_b = ekf.update(b, z, fused, R)
    assert fused.calls == ["f", "h"]
    for got, want in ((b, a), (post_b, post_a)):
        np.testing.assert_array_equal(got.mean, want.mean)
        np.testing.assert_array_equal(got.cov, want.cov)
    assert info_b.nis == info_a.nis
