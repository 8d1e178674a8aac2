"""Finite-difference Jacobians and check_jacobians; also the small models the other nonlinear tests use."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation.jacobians import check_jacobians, numerical_jacobian
from locmap.geometry.angles import wrap


class Unicycle:
    """x' = x + dt [v cos th, v sin th, w], u = [v, w]; vectorized over leading axes of x and u."""

    def __init__(self, dt: float = 0.1):
        self.dt = dt

    def f(self, x, u):
        x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
        th, v, w = x[..., 2], u[..., 0], u[..., 1]
        return np.stack(
            [
                x[..., 0] + self.dt * v * np.cos(th),
                x[..., 1] + self.dt * v * np.sin(th),
                wrap(th + self.dt * w),
            ],
            axis=-1,
        )

    def jacobians(self, x, u):
        c, s, v = np.cos(x[2]), np.sin(x[2]), u[0]
        F = np.array([[1.0, 0.0, -self.dt * v * s], [0.0, 1.0, self.dt * v * c], [0.0, 0.0, 1.0]])
        G = np.array([[self.dt * c, 0.0], [self.dt * s, 0.0], [0.0, self.dt]])
        return F, G

    def normalize(self, x):
        x = np.array(x, dtype=float)
        x[..., 2] = wrap(x[..., 2])
        return x


class RangeBearing:
    """z = [range, bearing] of a known landmark from the pose [x, y, th]; vectorized over leading axes."""

    def __init__(self, landmark):
        self.landmark = np.asarray(landmark, dtype=float)

    def h(self, x):
        x = np.asarray(x, dtype=float)
        d = self.landmark - x[..., :2]
        return np.stack(
            [np.hypot(d[..., 0], d[..., 1]), wrap(np.arctan2(d[..., 1], d[..., 0]) - x[..., 2])], -1
        )

    def jacobian(self, x):
        dx, dy = self.landmark - x[:2]
        q = dx * dx + dy * dy
        r = np.sqrt(q)
        return np.array([[-dx / r, -dy / r, 0.0], [dy / q, -dx / q, -1.0]])

    def residual(self, z, zhat):
        d = np.asarray(z, dtype=float) - zhat
        d[..., 1] = wrap(d[..., 1])
        return d


def test_numerical_jacobian_of_known_functions():
    fun = lambda x: np.array([np.sin(x[0]) * x[1], np.exp(x[1]), x[0] ** 2 * x[2], x[2] ** 3])
    x = np.array([0.7, -0.3, 1.9])
    exact = np.array(
        [
            [np.cos(x[0]) * x[1], np.sin(x[0]), 0.0],
            [0.0, np.exp(x[1]), 0.0],
            [2 * x[0] * x[2], 0.0, x[0] ** 2],
            [0.0, 0.0, 3 * x[2] ** 2],
        ]
    )
    J = numerical_jacobian(fun, x)
    assert J.shape == (4, 3)
    np.testing.assert_allclose(J, exact, rtol=0, atol=1e-9)
    # a quadratic has no third derivative: central differences are exact up to rounding for any step
    A = np.array([[2.0, -1.0], [0.5, 3.0]])
    quad = lambda x: np.array([x @ A @ x, 4.0 * x[0] - x[1]])
    x2 = np.array([1.5, -2.0])
    np.testing.assert_allclose(
        numerical_jacobian(quad, x2, eps=0.5), np.array([(A + A.T) @ x2, [4.0, -1.0]]), atol=1e-12
    )


def test_numerical_jacobian_large_values_scale_the_step():
    fun = lambda x: np.array([np.log(x[0]), x[0] * x[1]])
    x = np.array([1e6, 2e-3])
    np.testing.assert_allclose(numerical_jacobian(fun, x), [[1e-6, 0.0], [2e-3, 1e6]], rtol=1e-8, atol=1e-14)


def test_numerical_jacobian_with_wrapping_diff_across_pi():
    bearing = lambda x: wrap(np.array([np.arctan2(x[1], x[0])]))
    x = np.array([-1.0, 1e-12])  # bearing at +-pi: plain differences would jump by 2 pi
    wrapped = numerical_jacobian(bearing, x, diff=lambda a, b: wrap(a - b))
    np.testing.assert_allclose(wrapped, [[0.0, -1.0]], atol=1e-8)
    assert np.abs(numerical_jacobian(bearing, x)).max() > 1e3


def test_check_jacobians_passes_for_correct_models():
    x = np.array([1.0, -0.5, 3.1])  # heading near pi: differences across the wrap
    rep = check_jacobians(Unicycle(), x, u=np.array([1.2, -0.4]))
    assert rep.passed and rep.max_abs_error < 1e-8
    sensor = RangeBearing([4.0, 3.0])
    rep = check_jacobians(sensor, x)
    assert rep.passed and rep.max_abs_error < 1e-8
    # bearing near +-pi
    rep = check_jacobians(RangeBearing([-3.0, 0.0]), np.array([0.0, 1e-9, 0.0]))
    assert rep.passed


def test_check_jacobians_catches_a_wrong_jacobian():
    class WrongG(Unicycle):
        def jacobians(self, x, u):
            F, G = super().jacobians(x, u)
            G = G.copy()
            G[1, 0] = -G[1, 0]  # sign error in d y / d v
            return F, G

    x = np.array([0.0, 0.0, 0.8])
    rep = check_jacobians(WrongG(), x, u=np.array([1.0, 0.1]))
    assert not rep.passed
    assert rep.worst == "G[1, 0]"
    np.testing.assert_allclose(rep.max_abs_error, 2 * 0.1 * np.sin(0.8), rtol=1e-6)

    class WrongH(RangeBearing):
        def jacobian(self, x):
            return super().jacobian(x)[:, [1, 0, 2]]  # columns swapped

    rep = check_jacobians(WrongH([4.0, 3.0]), x)
    assert not rep.passed and rep.max_rel_error > 0.1


def test_check_jacobians_shape_errors():
    class BadShape(RangeBearing):
        def jacobian(self, x):
            return super().jacobian(x)[:, :2]

    with pytest.raises(InputError, match=r"analytic H has shape \(2, 2\), expected \(2, 3\)"):
        check_jacobians(BadShape([1.0, 1.0]), np.zeros(3))
    with pytest.raises(InputError, match="x must be a 1-D array"):
        numerical_jacobian(lambda x: x, np.zeros((2, 2)))
    with pytest.raises(InputError, match="motion model"):
        check_jacobians(RangeBearing([1.0, 1.0]), np.zeros(3), u=np.zeros(2))
