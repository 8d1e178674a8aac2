"""Range, bearing, range-bearing and position models: closed forms, offsets, Jacobians by finite differences,
batched prediction, the range-bearing inverse, and wrapped residuals."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import GeometryError, InputError
from locmap.estimation.interfaces import MeasurementModel
from locmap.geometry.angles import wrap
from locmap.models.sensors import Bearing, Position, Range, RangeBearing


def numjac(fun, x, eps=1e-6, diff=None):
    """Central differences d fun / dx, (k, n); ``diff(a, b)`` replaces a - b (to wrap angles)."""
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = eps
        a, b = fun(x + dx), fun(x - dx)
        cols.append((a - b if diff is None else diff(a, b)) / (2 * eps))
    return np.stack(cols, axis=-1)


OFFSETS = [np.zeros(3), np.array([0.3, -0.1, 0.4])]
CASES = [
    (np.array([0.0, 0.0, 0.0]), np.array([3.0, 4.0])),
    (np.array([1.0, -2.0, 2.8]), np.array([-4.0, -1.5])),  # bearing near +-pi
    (np.array([-3.0, 0.5, -1.2]), np.array([-3.2, 0.9])),  # close
]


@pytest.mark.parametrize("cls", [Range, Bearing, RangeBearing])
@pytest.mark.parametrize("offset", OFFSETS)
@pytest.mark.parametrize("x, lm", CASES)
def test_point_sensor_jacobians(cls, offset, x, lm):
    sensor = cls(offset=offset)
    H_x, H_l = sensor.jacobians(x, lm)
    k = 2 if cls is RangeBearing else 1
    assert H_x.shape == (k, 3) and H_l.shape == (k, 2)
    np.testing.assert_allclose(H_x, numjac(lambda xx: sensor.h(xx, lm), x, diff=sensor.residual), atol=1e-8)
    np.testing.assert_allclose(H_l, numjac(lambda ll: sensor.h(x, ll), lm, diff=sensor.residual), atol=1e-8)
    model = sensor.toward(lm)
    assert isinstance(model, MeasurementModel)
    np.testing.assert_allclose(model.h(x), sensor.h(x, lm))
    np.testing.assert_allclose(model.jacobian(x), H_x)
    z, H = model.h_and_jacobian(x)
    np.testing.assert_array_equal(z, sensor.h(x, lm))
    np.testing.assert_array_equal(H, H_x)


def test_closed_forms_and_offsets():
    rb = RangeBearing()
    np.testing.assert_allclose(rb.h([0.0, 0.0, 0.0], [3.0, 4.0]), [5.0, np.arctan2(4.0, 3.0)])
    np.testing.assert_allclose(rb.h([0.0, 0.0, np.pi / 2], [0.0, 2.0]), [2.0, 0.0])
    np.testing.assert_allclose(rb.h([1.0, 1.0, 0.0], [1.0, 0.0]), [1.0, -np.pi / 2])
    # a sensor 1 m ahead of a robot facing +y sits at (0, 1); a landmark at (0, 3) is 2 m straight ahead
    np.testing.assert_allclose(
        RangeBearing(offset=[1.0, 0.0, 0.0]).h([0.0, 0.0, np.pi / 2], [0.0, 3.0]), [2, 0]
    )
    # a sensor turned left by 90 degrees sees a landmark on the robot's left straight ahead
    np.testing.assert_allclose(RangeBearing(offset=[0.0, 0.0, np.pi / 2]).h([0, 0, 0], [0.0, 2.0]), [2, 0])
    np.testing.assert_allclose(Range(offset=[0.0, 0.5, 0.0]).h([0, 0, 0], [0.0, 2.0]), [1.5])
    np.testing.assert_allclose(Bearing().h([0.0, 0.0, 3.0], [-1.0, 0.0]), [np.pi - 3.0])
    np.testing.assert_allclose(
        RangeBearing(offset=[0.2, 0.1, 0.3]).sensor_pose([1.0, 2.0, np.pi / 2]), [0.9, 2.2, np.pi / 2 + 0.3]
    )


def test_residuals_wrap_bearings():
    np.testing.assert_allclose(RangeBearing().residual([1.0, 3.1], [0.5, -3.1]), [0.5, 6.2 - 2 * np.pi])
    np.testing.assert_allclose(Bearing().residual([-3.1], [3.1]), [2 * np.pi - 6.2])
    np.testing.assert_allclose(Range().residual([1.0], [3.5]), [-2.5])
    z = RangeBearing().residual(np.array([[1.0, 3.0], [2.0, -3.0]]), np.array([[0.0, -3.0], [0.0, 3.0]]))
    np.testing.assert_allclose(z[:, 1], wrap([6.0, -6.0]))


def test_batched_prediction_matches_single_states():
    rng = np.random.default_rng(3)
    states = rng.normal(size=(7, 3)) * [2, 2, 2]
    landmarks = rng.uniform(-5, 5, size=(5, 2))
    for cls in (Range, Bearing, RangeBearing):
        sensor = cls(offset=[0.1, 0.2, -0.3], landmarks=landmarks)
        Z = sensor.predict(states)
        assert Z.shape == (7, 5, 2 if cls is RangeBearing else 1)
        for p, m in np.ndindex(7, 5):
            np.testing.assert_allclose(Z[p, m], sensor.h(states[p], landmarks[m]), atol=1e-14)
            np.testing.assert_allclose(sensor.toward(landmarks[m]).h(states)[p], Z[p, m], atol=1e-14)
        # batched Jacobians too
        H_x, _ = sensor.jacobians(states[:, None, :], landmarks)
        np.testing.assert_allclose(H_x[4, 2], sensor.jacobians(states[4], landmarks[2])[0], atol=1e-14)
    assert RangeBearing().predict(states.reshape(7, 1, 3), landmarks).shape == (7, 1, 5, 2)
    with pytest.raises(InputError, match="landmarks"):
        RangeBearing().predict(states)


@pytest.mark.parametrize("offset", OFFSETS)
def test_range_bearing_inverse(offset):
    sensor = RangeBearing(offset=offset)
    rng = np.random.default_rng(8)
    X = rng.normal(size=(10, 3)) * [3, 3, 2]
    L = rng.uniform(-6, 6, size=(10, 2))
    Z = sensor.h(X, L)
    np.testing.assert_allclose(sensor.inverse(X, Z), L, atol=1e-12)
    z = np.array([2.5, -2.9])
    for x in X[:3]:
        np.testing.assert_allclose(sensor.h(x, sensor.inverse(x, z)), z, atol=1e-12)
        L_x, L_z = sensor.inverse_jacobians(x, z)
        np.testing.assert_allclose(L_x, numjac(lambda xx: sensor.inverse(xx, z), x), atol=1e-8)
        np.testing.assert_allclose(L_z, numjac(lambda zz, x=x: sensor.inverse(x, zz), z), atol=1e-8)
        # the inverse undoes h to first order: H_l L_z = I
        H_x, H_l = sensor.jacobians(x, sensor.inverse(x, z))
        np.testing.assert_allclose(H_l @ L_z, np.eye(2), atol=1e-10)
        np.testing.assert_allclose(H_x + H_l @ L_x, 0.0, atol=1e-10)


@pytest.mark.parametrize("offset", OFFSETS)
def test_position(offset):
    gnss = Position(offset=offset)
    assert isinstance(gnss, MeasurementModel)
    x = np.array([1.0, 2.0, 0.7])
    np.testing.assert_allclose(gnss.jacobian(x), numjac(gnss.h, x), atol=1e-9)
    c, s = np.cos(0.7), np.sin(0.7)
    np.testing.assert_allclose(
        gnss.h(x), [1 + c * offset[0] - s * offset[1], 2 + s * offset[0] + c * offset[1]]
    )
    X = np.random.default_rng(0).normal(size=(4, 3))
    np.testing.assert_allclose(gnss.h(X)[2], gnss.h(X[2]))
    np.testing.assert_allclose(gnss.jacobian(X)[3], gnss.jacobian(X[3]))


def test_user_errors():
    with pytest.raises(InputError, match="offset"):
        RangeBearing(offset=[1.0, 2.0])
    with pytest.raises(InputError, match="offset"):
        Position(offset=[0.0, np.nan, 0.0])
    with pytest.raises(InputError, match="landmark"):
        Range().toward([1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="landmarks"):
        RangeBearing(landmarks=np.zeros((3, 3)))
    with pytest.raises(InputError, match="x must have shape"):
        Bearing().h([1.0, 2.0], [0.0, 0.0])
    with pytest.raises(GeometryError, match="on the landmark"):
        RangeBearing().jacobians([1.0, 1.0, 0.0], [1.0, 1.0])
