"""The partitioned EKF (locmap.estimation.partitioned) against the generic EKF with zero-padded Jacobians on
random nonlinear models, random sizes and random state subsets; the IEKF's fixed point against the
Gauss-Newton optimality condition."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation import ekf, partitioned
from locmap.estimation.gaussian import Gaussian
from locmap.estimation.jacobians import check_jacobians
from locmap.geometry.angles import wrap


class SubMotion:
    """A random nonlinear step of a k-state sub-state: s' = s + 0.2 tanh(A s) + B u + 0.05 s_rev^2."""

    def __init__(self, rng, k, m):
        self.A, self.B = rng.standard_normal((k, k)), 0.3 * rng.standard_normal((k, m))

    def f(self, s, u):
        return s + 0.2 * np.tanh(self.A @ s) + self.B @ u + 0.05 * s[::-1] ** 2

    def jacobians(self, s, u):
        F = np.eye(len(s)) + 0.2 * (1.0 - np.tanh(self.A @ s) ** 2)[:, None] * self.A
        F += np.fliplr(np.diag(0.1 * s[::-1]))
        return F, self.B


class SubReading:
    """A random nonlinear reading of m <= 3 values of a sub-state: [range, bearing (wrapped), a quadratic]."""

    def __init__(self, rng, k, m):
        self.c, self.w, self.m = rng.uniform(3.0, 5.0, 2), rng.standard_normal(k), m

    def h(self, s):
        d = self.c - s[:2]
        full = np.array([np.hypot(*d), wrap(np.arctan2(d[1], d[0]) - s[2]), self.w @ s + 0.1 * s[0] ** 2])
        return full[: self.m]

    def jacobian(self, s):
        d = self.c - s[:2]
        q = d @ d
        H = np.zeros((3, len(s)))
        H[0, :2] = -d / np.sqrt(q)
        H[1, :3] = d[1] / q, -d[0] / q, -1.0
        H[2] = self.w
        H[2, 0] += 0.2 * s[0]
        return H[: self.m]

    def residual(self, z, zhat):
        e = np.asarray(z, dtype=float) - zhat
        if self.m >= 2:
            e[1] = wrap(e[1])
        return e


def padded(n, idx, motion=None, reading=None, angle=None):
    """The model over the whole state: identity outside ``idx`` for a step, zero columns for a reading."""
    idx = np.asarray(idx)

    def f(x, u):
        out = x.copy()
        out[idx] = motion.f(x[idx], u)
        return out

    def F(x, u):
        out = np.eye(n)
        out[np.ix_(idx, idx)] = motion.jacobians(x[idx], u)[0]
        return out

    def G(x, u):
        out = np.zeros((n, motion.B.shape[1]))
        out[idx] = motion.B
        return out

    def H(x):
        out = np.zeros((reading.m, n))
        out[:, idx] = reading.jacobian(x[idx])
        return out

    return ekf.FunctionModel(
        f=f if motion else None,
        F=F if motion else None,
        G=G if motion else None,
        h=(lambda x: reading.h(x[idx])) if reading else None,
        H=H if reading else None,
        residual=reading.residual if reading else None,
        normalize=(lambda x: _wrapped(x, angle)) if angle is not None else None,
    )


def _wrapped(x, angle):
    x = np.array(x, dtype=float)
    x[angle] = wrap(x[angle])
    return x


def random_prior(rng, n):
    A = rng.standard_normal((n, n))
    return Gaussian(rng.standard_normal(n), A @ A.T / n + 0.05 * np.eye(n))


@pytest.mark.parametrize("seed", range(6))
def test_predict_and_update_equal_the_generic_ekf(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 30))
    angle = int(rng.integers(n))
    prior = random_prior(rng, n)
    x, P = prior.mean.copy(), prior.cov.copy()
    belief = prior
    rejected = 0
    for step in range(12):
        k = int(rng.integers(3, min(n, 8) + 1))
        idx = np.sort(rng.choice(n, k, replace=False))
        sub = idx if step % 3 else slice(int(idx[0]), int(idx[0]) + k) if idx[0] + k <= n else idx
        sub_idx = np.arange(n)[sub]
        motion = SubMotion(rng, k, 2)
        u, U = rng.standard_normal(2), np.diag(rng.uniform(0.01, 0.1, 2))
        Q = np.diag(rng.uniform(0.0, 0.01, k))
        before = x[sub_idx].copy()
        F = partitioned.predict(x, P, sub, motion, u, U, Q)
        Q_full = np.zeros((n, n))
        Q_full[np.ix_(sub_idx, sub_idx)] = Q
        belief = ekf.predict(belief, padded(n, sub_idx, motion), u, U, Q_full)
        np.testing.assert_array_equal(F, motion.jacobians(before, u)[0])
        np.testing.assert_allclose(x, belief.mean, rtol=0, atol=1e-10)
        np.testing.assert_allclose(P, belief.cov, rtol=0, atol=1e-10)

        m = int(rng.integers(1, 4))
        reading = SubReading(rng, k, m)
        C = rng.standard_normal((m, m))
        R = 0.1 * C @ C.T + 0.01 * np.eye(m)
        z = reading.h(x[sub_idx]) + rng.multivariate_normal(np.zeros(m), R)
        if step % 4 == 3:
            z = z + 5.0  # an outlier for the gate
        info = partitioned.update(x, P, sub, z, reading, R, gate=0.99, normalize=lambda v: _wrapped(v, angle))
        belief, ref = ekf.update(belief, z, padded(n, sub_idx, reading=reading, angle=angle), R, gate=0.99)
        assert info.accepted == ref.accepted
        rejected += not info.accepted
        np.testing.assert_allclose(x, belief.mean, rtol=0, atol=1e-10)
        np.testing.assert_allclose(P, belief.cov, rtol=0, atol=1e-10)
        for name in ("innovation", "S", "K"):
            np.testing.assert_allclose(getattr(info, name), getattr(ref, name), rtol=0, atol=1e-10)
        assert info.nis == pytest.approx(ref.nis, rel=1e-10, abs=1e-12)
        assert info.log_likelihood == pytest.approx(ref.log_likelihood, rel=1e-10, abs=1e-12)
        np.testing.assert_array_equal(P, P.T)  # the downdate W W^T keeps P symmetric
    assert rejected >= 1


def test_models_jacobians_match_finite_differences():
    rng = np.random.default_rng(1)
    motion, reading = SubMotion(rng, 5, 2), SubReading(rng, 5, 3)
    s = rng.standard_normal(5)
    assert check_jacobians(motion, s, rng.standard_normal(2)).passed
    assert check_jacobians(reading, s).passed


def test_predict_diagonal_equals_a_linear_predict():
    rng = np.random.default_rng(2)
    n = 9
    prior = random_prior(rng, n)
    x, P = prior.mean.copy(), prior.cov.copy()
    idx = np.array([1, 4, 5, 8])
    d, q = rng.uniform(0.5, 1.0, 4), rng.uniform(0.0, 0.1, 4)
    partitioned.predict_diagonal(x, P, idx, d, q)
    F, Q = np.eye(n), np.zeros((n, n))
    F[idx, idx], Q[idx, idx] = d, q
    ref = ekf.predict(prior, ekf.FunctionModel(f=lambda x, u: F @ x, F=F), Q=Q)
    np.testing.assert_allclose(x, ref.mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(P, ref.cov, rtol=0, atol=1e-12)


def test_iterated_update_reaches_the_gauss_newton_optimum():
    """At the IEKF's fixed point x+ the MAP cost's gradient vanishes:
    P^-1 (x+ - x) = H(x+)^T R^-1 (z - h(x+))."""
    rng = np.random.default_rng(3)
    n, idx = 7, np.array([0, 1, 2, 5])
    prior = random_prior(rng, n)
    reading = SubReading(rng, 4, 2)
    R = np.diag([0.01, 0.001])
    z = reading.h(prior.mean[idx]) + np.array([0.4, -0.2])
    x, P = prior.mean.copy(), prior.cov.copy()
    once = prior.mean.copy()
    partitioned.update(once, prior.cov.copy(), idx, z, reading, R)
    info = partitioned.update(x, P, idx, z, reading, R, iterations=30)
    H = np.zeros((2, n))
    H[:, idx] = reading.jacobian(x[idx])
    gradient = np.linalg.solve(prior.cov, x - prior.mean) - H.T @ np.linalg.solve(
        R, reading.residual(z, reading.h(x[idx]))
    )
    assert np.max(np.abs(gradient)) < 1e-4 * np.max(np.abs(np.linalg.solve(prior.cov, once - prior.mean)))
    assert info.nis == pytest.approx(
        partitioned.update(prior.mean.copy(), prior.cov.copy(), idx, z, reading, R).nis
    )


def test_errors_name_the_problem():
    x, P = np.zeros(4), np.eye(4)
    reading = SubReading(np.random.default_rng(0), 3, 2)
    with pytest.raises(InputError, match="R"):
        partitioned.update(x, P, [0, 1, 2], np.zeros(2), reading, np.eye(3))
    with pytest.raises(InputError, match="positive definite"):
        partitioned.update(x, P, [0, 1, 2], np.zeros(2), reading, -10 * np.eye(2))
    with pytest.raises(InputError, match="u_cov needs"):
        partitioned.predict(x, P, [0, 1, 2], SubMotion(np.random.default_rng(0), 3, 2), None, np.eye(2))
