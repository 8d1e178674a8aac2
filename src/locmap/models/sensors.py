"""Measurement models of a planar robot: range, bearing and range-bearing to a point, and position fixes.

The robot pose is ``x = [x, y, theta]`` in the world frame. A sensor sits at ``offset = [ox, oy, otheta]`` in
the body frame: its world pose is ``p + R(theta) [ox, oy]`` with heading ``theta + otheta``. A landmark
``l = [lx, ly]`` seen from the sensor at ``s`` with heading ``phi`` has ``d = l - s``,

    range   r = |d|                              [m]
    bearing b = atan2(d_y, d_x) - phi, wrapped   [rad], counter-clockwise from the sensor's x axis.

The point sensors take the landmark as a second argument: ``h(x, landmark)``,
``jacobians(x, landmark) -> (H_x, H_l)`` (H_l for SLAM), batched
``predict(states (..., 3), landmarks (M, 2)) -> (..., M, k)`` for particle filters, and ``toward(landmark)``
returns the MeasurementModel (``h(x)``, ``jacobian(x)``, ``residual``) an estimator takes.
``RangeBearing.inverse`` places a landmark from a reading (SLAM initialization). ``Position`` is itself a
MeasurementModel. Every Jacobian is analytic. Noise R is the estimator's argument, not the model's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._checks import as_points
from ..errors import GeometryError, InputError
from ..geometry.angles import wrap
from .motion import batch_vector, wrap_heading

__all__ = ["Bearing", "Position", "Range", "RangeBearing", "Toward"]


@dataclass(frozen=True)
class _PointSensor:
    """Shared geometry of the sensors that observe a point landmark. ``landmarks`` (M, 2) is an optional map.

    A subclass gives the reading from d = l - s and the sensor heading phi (``_reading(d, phi)``), its
    derivative with respect to d (``_reading_jacobian(d)``, (..., k, 2)) and -dh/dphi (``_heading_row()``,
    (k,)).
    """

    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    landmarks: np.ndarray | None = None

    def __post_init__(self):
        offset = np.asarray(self.offset, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise InputError(
                f"offset must be [x, y, theta] of the sensor in the body frame, got {self.offset!r}"
            )
        object.__setattr__(self, "offset", offset)
        if self.landmarks is not None:
            object.__setattr__(self, "landmarks", as_points(self.landmarks, "landmarks", 2))

    def h(self, x, landmark) -> np.ndarray:
        """Predicted reading ``(..., k)`` of landmark(s) ``(..., 2)`` from pose(s) ``(..., 3)``, broadcast."""
        d, _, phi = self._relative(x, landmark)
        return self._reading(d, phi)

    def jacobians(self, x, landmark) -> tuple[np.ndarray, np.ndarray]:
        """(H_x ``(..., k, 3)``, H_l ``(..., k, 2)``): derivatives of h with respect to pose and landmark."""
        return self.h_and_jacobians(x, landmark)[1:]

    def h_and_jacobians(self, x, landmark) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(h, H_x, H_l) of ``h`` and ``jacobians`` from one evaluation of the geometry."""
        d, dw, phi = self._relative(x, landmark)
        H_d = self._reading_jacobian(d)  # dh/dd, (..., k, 2)
        H_x = np.empty(H_d.shape[:-1] + (3,))
        H_x[..., :2] = -H_d
        # d = l - p - w(theta): dd/dtheta = -dw/dtheta; the bearing also loses the sensor's heading 1:1.
        H_x[..., 2] = -np.einsum("...kj,...j->...k", H_d, dw) - self._heading_row()
        return self._reading(d, phi), H_x, H_d

    def predict(self, states, landmarks=None) -> np.ndarray:
        """Readings ``(..., M, k)`` of every landmark ``(M, 2)`` (default: the map) from each state."""
        lm = self._map(landmarks)
        states = batch_vector(states, "states", 3)
        return self.h(states[..., None, :], lm)

    def toward(self, landmark) -> Toward:
        """The MeasurementModel of this sensor observing the landmark at ``landmark`` [x, y] (world frame)."""
        lm = np.asarray(landmark, dtype=float)
        if lm.shape != (2,) or not np.all(np.isfinite(lm)):
            raise InputError(f"landmark must be a finite [x, y], got shape {lm.shape}")
        return Toward(self, lm)

    def sensor_pose(self, x) -> np.ndarray:
        """World pose(s) ``(..., 3)`` of the sensor mounted at ``offset`` on the robot at ``x`` (..., 3)."""
        x = batch_vector(x, "x", 3)
        c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
        ox, oy, oth = self.offset
        return np.stack(
            [x[..., 0] + c * ox - s * oy, x[..., 1] + s * ox + c * oy, wrap(x[..., 2] + oth)], axis=-1
        )

    def _relative(self, x, landmark):
        """d = l - s (..., 2), dw/dtheta of the lever arm (..., 2) and the sensor heading (...)."""
        x = batch_vector(x, "x", 3)
        lm = batch_vector(landmark, "landmark", 2)
        c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
        ox, oy, oth = self.offset
        wx, wy = c * ox - s * oy, s * ox + c * oy
        d = np.stack([lm[..., 0] - x[..., 0] - wx, lm[..., 1] - x[..., 1] - wy], axis=-1)
        dw = np.stack([-wy, wx], axis=-1)
        return d, np.broadcast_to(dw, d.shape), x[..., 2] + oth

    def _map(self, landmarks) -> np.ndarray:
        if landmarks is None:
            if self.landmarks is None:
                raise InputError("predict needs landmarks: pass them or build the sensor with landmarks=")
            return self.landmarks
        return as_points(landmarks, "landmarks", 2)


@dataclass(frozen=True)
class Range(_PointSensor):
    """Distance [m] from the sensor to a point landmark: z = [r], k = 1."""

    def residual(self, z, zhat) -> np.ndarray:
        """z - zhat."""
        return np.asarray(z, dtype=float) - np.asarray(zhat, dtype=float)

    def _reading(self, d, phi):
        return np.linalg.norm(d, axis=-1, keepdims=True)

    def _reading_jacobian(self, d):
        return (d / _distance(d)[..., None])[..., None, :]

    def _heading_row(self):
        return np.zeros(1)


@dataclass(frozen=True)
class Bearing(_PointSensor):
    """Direction [rad] of a point landmark from the sensor's x axis, wrapped: z = [b], k = 1."""

    def residual(self, z, zhat) -> np.ndarray:
        """z - zhat, wrapped to [-pi, pi)."""
        return wrap(np.asarray(z, dtype=float) - np.asarray(zhat, dtype=float))

    def _reading(self, d, phi):
        return wrap(np.arctan2(d[..., 1], d[..., 0]) - phi)[..., None]

    def _reading_jacobian(self, d):
        q = _distance(d) ** 2
        return np.stack([-d[..., 1] / q, d[..., 0] / q], axis=-1)[..., None, :]

    def _heading_row(self):
        return np.ones(1)


@dataclass(frozen=True)
class RangeBearing(_PointSensor):
    """Range [m] and bearing [rad] of a point landmark: z = [r, b], k = 2 (the bearing wrapped)."""

    def residual(self, z, zhat) -> np.ndarray:
        """z - zhat with the bearing wrapped to [-pi, pi)."""
        r = np.asarray(z, dtype=float) - np.asarray(zhat, dtype=float)
        r[..., 1] = wrap(r[..., 1])
        return r

    def inverse(self, x, z) -> np.ndarray:
        """The landmark ``[lx, ly]`` (..., 2), world frame, seen at reading ``z = [r, b]`` from pose ``x``."""
        s, r, a = self._inverse_parts(x, z)
        return s[..., :2] + r[..., None] * np.stack([np.cos(a), np.sin(a)], axis=-1)

    def inverse_jacobians(self, x, z) -> tuple[np.ndarray, np.ndarray]:
        """(L_x ``(..., 2, 3)``, L_z ``(..., 2, 2)``): derivatives of ``inverse`` with respect to x and z."""
        x = batch_vector(x, "x", 3)
        s, r, a = self._inverse_parts(x, z)
        ca, sa = np.cos(a), np.sin(a)
        c, sn = np.cos(x[..., 2]), np.sin(x[..., 2])
        ox, oy, _ = self.offset
        shape = np.broadcast_shapes(x.shape[:-1], r.shape)
        L_x = np.zeros(shape + (2, 3))
        L_x[..., 0, 0] = L_x[..., 1, 1] = 1.0
        L_x[..., 0, 2] = -sn * ox - c * oy - r * sa
        L_x[..., 1, 2] = c * ox - sn * oy + r * ca
        L_z = np.empty(shape + (2, 2))
        L_z[..., 0, 0], L_z[..., 1, 0] = ca, sa
        L_z[..., 0, 1], L_z[..., 1, 1] = -r * sa, r * ca
        return L_x, L_z

    def _inverse_parts(self, x, z):
        z = batch_vector(z, "z", 2)
        s = self.sensor_pose(x)
        return s, z[..., 0], s[..., 2] + z[..., 1]

    def _reading(self, d, phi):
        r = np.linalg.norm(d, axis=-1)
        return np.stack([r, wrap(np.arctan2(d[..., 1], d[..., 0]) - phi)], axis=-1)

    def _reading_jacobian(self, d):
        r = _distance(d)
        q = r * r
        rows = [
            np.stack([d[..., 0] / r, d[..., 1] / r], axis=-1),
            np.stack([-d[..., 1] / q, d[..., 0] / q], -1),
        ]
        return np.stack(rows, axis=-2)

    def _heading_row(self):
        return np.array([0.0, 1.0])


@dataclass(frozen=True)
class Toward:
    """A point sensor observing one landmark ``landmark`` [x, y]: the MeasurementModel an estimator takes."""

    sensor: _PointSensor
    landmark: np.ndarray

    def h(self, x) -> np.ndarray:
        """Predicted reading ``(k,)`` (or ``(..., k)`` for a batch of poses)."""
        return self.sensor.h(x, self.landmark)

    def jacobian(self, x) -> np.ndarray:
        """dh/dx ``(k, 3)`` at pose ``x``."""
        return self.sensor.jacobians(x, self.landmark)[0]

    def h_and_jacobian(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(h(x), dh/dx) from one evaluation (the EKF's preferred call)."""
        z, H, _ = self.sensor.h_and_jacobians(x, self.landmark)
        return z, H

    def residual(self, z, zhat) -> np.ndarray:
        """z - zhat, bearings wrapped."""
        return self.sensor.residual(z, zhat)

    def normalize(self, x) -> np.ndarray:
        """The state with its heading wrapped (``locmap.models.motion.wrap_heading``)."""
        return wrap_heading(x)


@dataclass(frozen=True)
class Position:
    """A position fix (GNSS-like): z = [x, y] [m] of an antenna at ``offset`` [x, y, theta] in the body frame.

    z = p + R(theta) [ox, oy] (the offset's heading does not matter). A MeasurementModel by itself.
    """

    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        offset = np.asarray(self.offset, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise InputError(
                f"offset must be [x, y, theta] of the antenna in the body frame, got {self.offset!r}"
            )
        object.__setattr__(self, "offset", offset)

    def h(self, x) -> np.ndarray:
        """Antenna position(s) ``(..., 2)`` [m] in the world frame for pose(s) ``(..., 3)``."""
        x = batch_vector(x, "x", 3)
        c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
        ox, oy, _ = self.offset
        return np.stack([x[..., 0] + c * ox - s * oy, x[..., 1] + s * ox + c * oy], axis=-1)

    def jacobian(self, x) -> np.ndarray:
        """dh/dx ``(..., 2, 3)``."""
        x = batch_vector(x, "x", 3)
        c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
        ox, oy, _ = self.offset
        H = np.zeros(x.shape[:-1] + (2, 3))
        H[..., 0, 0] = H[..., 1, 1] = 1.0
        H[..., 0, 2] = -s * ox - c * oy
        H[..., 1, 2] = c * ox - s * oy
        return H

    def residual(self, z, zhat) -> np.ndarray:
        """z - zhat."""
        return np.asarray(z, dtype=float) - np.asarray(zhat, dtype=float)

    def normalize(self, x) -> np.ndarray:
        """The state with its heading wrapped (``locmap.models.motion.wrap_heading``)."""
        return wrap_heading(x)


def _distance(d: np.ndarray) -> np.ndarray:
    """|d| (...), refusing zero: the Jacobians are undefined with the sensor on the landmark."""
    r = np.linalg.norm(d, axis=-1)
    if np.any(r == 0.0):
        raise GeometryError("the sensor is on the landmark: range and bearing Jacobians are undefined")
    return r
