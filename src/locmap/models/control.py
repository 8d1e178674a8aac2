"""The dynamic feedback-linearizing controller (12.87)-(12.93) of a unicycle-type WMR tracking a trajectory.

The output is the position y = [x, y] (12.87a) of the pose [x, y, theta]; its derivative
y' = v [cos theta, sin theta] (12.87b) does not involve omega, so a dynamic compensator makes the speed a
state, v = xi with xi' = a (12.88), a the linear acceleration. Then y' = xi [cos theta, sin theta] (12.89) and

    (12.90)  y'' = D [a, omega],   D = [[cos theta, -xi sin theta], [sin theta, xi cos theta]],   (12.91)

with det D = xi, nonsingular while the robot moves. Choosing the new inputs (12.92)
r = y_d'' + K_d (y_d' - y') + K_p (y_d - y) (a linear PD law on the tracking error) and solving (12.90)
gives the controller (12.93):

    xi' = r_1 cos theta + r_2 sin theta,   v = xi,   omega = (r_2 cos theta - r_1 sin theta) / xi,

under which the position error obeys e'' + K_d e' + K_p e = 0 and converges for positive gains.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["FeedbackLinearizing", "StraightLine", "cross_track_error"]


@dataclass(frozen=True)
class StraightLine:
    """The desired trajectory: from ``start (x0, y0)`` [m] along the direction ``angle`` [rad] to the x
    axis at the constant ``speed`` [m/s]."""

    angle: float
    speed: float
    start: tuple[float, float] = (0.0, 0.0)

    def at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity and acceleration ``(..., 2)`` at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)[..., None]
        direction = np.array([np.cos(self.angle), np.sin(self.angle)])
        p = np.asarray(self.start, dtype=float) + self.speed * t * direction
        v = np.broadcast_to(self.speed * direction, p.shape).copy()
        return p, v, np.zeros_like(p)


@dataclass(frozen=True)
class FeedbackLinearizing:
    """The controller (12.93) with PD gains ``kp`` [1/s^2] and ``kd`` [1/s] on each position axis.

    ``min_speed`` [m/s] keeps the decoupling matrix (12.91) invertible: |xi| is held at least that large
    when omega is computed.
    """

    kp: float = 1.0
    kd: float = 2.0
    min_speed: float = 0.02

    def __post_init__(self):
        for name in ("kp", "kd", "min_speed"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a finite positive number, got {value!r}")

    def command(self, pose, xi: float, p_d, v_d, a_d) -> tuple[float, float]:
        """(a, omega): the compensator's acceleration xi' [m/s^2] and the turn rate [rad/s], (12.92)-(12.93).

        ``pose`` [x, y, theta] and speed ``xi`` [m/s] are the robot's (estimated) state; ``p_d``, ``v_d``,
        ``a_d`` the desired position, velocity and acceleration (2,).
        """
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (3,):
            raise InputError(f"pose must have shape (3,), got {pose.shape}")
        c, s = np.cos(pose[2]), np.sin(pose[2])
        velocity = xi * np.array([c, s])
        r = (
            np.asarray(a_d, dtype=float)
            + self.kd * (np.asarray(v_d, dtype=float) - velocity)
            + self.kp * (np.asarray(p_d, dtype=float) - pose[:2])
        )
        speed = xi if abs(xi) >= self.min_speed else np.copysign(self.min_speed, xi)
        return float(r[0] * c + r[1] * s), float((r[1] * c - r[0] * s) / speed)


def cross_track_error(positions, line: StraightLine) -> np.ndarray:
    """Signed distance [m] of ``positions (..., 2)`` from the line (positive to its left)."""
    p = np.asarray(positions, dtype=float) - np.asarray(line.start, dtype=float)
    return np.cos(line.angle) * p[..., 1] - np.sin(line.angle) * p[..., 0]
