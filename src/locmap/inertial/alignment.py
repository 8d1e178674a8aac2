"""Initial alignment: leveling from the accelerometers, gyro bias over a static window, heading given or from
GNSS course over ground, and a detector of standing still.

Yaw here is the ENU yaw of the vehicle's forward axis, counter-clockwise from east; the true heading
(clockwise from north) is pi/2 - yaw (``heading_from_yaw``, its own inverse).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix, as_vector
from ..errors import InputError
from ..geometry import so3
from .navframe import NavFrame

__all__ = [
    "Alignment",
    "course_at",
    "course_over_ground",
    "heading_from_yaw",
    "level",
    "so3_angle",
    "static_alignment",
    "stationary",
]


@dataclass(frozen=True)
class Alignment:
    """``R`` = C_b^n at the end of the static window, gyro bias ``bg`` (3,) [rad/s], and the mean specific
    force magnitude ``gravity`` [m/s^2] the accelerometers read (a check against normal gravity)."""

    R: np.ndarray
    bg: np.ndarray
    gravity: float


def static_alignment(gyro, accel, yaw: float, frame: NavFrame, forward=(1.0, 0.0, 0.0)) -> Alignment:
    """Align from a static window of samples ``gyro``, ``accel`` (N, 3) and a given ``yaw`` [rad] of the body
    axis ``forward`` (3,).

    At rest f^b = -C^T g^n, so the body's up axis is the mean specific force's direction u^b (leveling);
    ``level`` then turns the forward axis's horizontal part to ``yaw``. The gyros read the Earth's rate
    C^T omega_ie^n plus their bias, so bg = mean(omega~) - C^T omega_ie^n.
    """
    gyro = as_matrix(gyro, "gyro", (None, 3))
    accel = as_matrix(accel, "accel", (gyro.shape[0], 3))
    if gyro.shape[0] < 2:
        raise InputError("static_alignment needs at least two samples")
    f = accel.mean(axis=0)
    R = level(f, yaw, forward)
    return Alignment(R, gyro.mean(axis=0) - R.T @ frame.omega_ie, float(np.linalg.norm(f)))


def level(up_body, yaw: float, forward=(1.0, 0.0, 0.0)) -> np.ndarray:
    """C_b^n (3, 3) taking body vector ``up_body`` to ENU up and the horizontal part of ``forward`` to yaw.

    The body triad (forward_h, up x forward_h, up) maps onto the ENU triad ([cos yaw, sin yaw, 0], ..., e_up).
    """
    u = as_vector(up_body, "up_body", 3)
    fwd = as_vector(forward, "forward", 3)
    u = u / np.linalg.norm(u)
    x = fwd - (fwd @ u) * u
    if np.linalg.norm(x) < 1e-6:
        raise InputError("forward must not be parallel to the up direction")
    x = x / np.linalg.norm(x)
    body = np.column_stack([x, np.cross(u, x), u])
    xn = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    nav = np.column_stack([xn, np.cross([0.0, 0.0, 1.0], xn), [0.0, 0.0, 1.0]])
    return nav @ body.T


def course_over_ground(v_enu) -> np.ndarray:
    """ENU yaw [rad] of horizontal velocities ``v_enu`` (..., 2 or 3): atan2(v_north, v_east)."""
    v = np.asarray(v_enu, dtype=float)
    return np.arctan2(v[..., 1], v[..., 0])


def course_at(t, xy, t_at: float, window: float = 3.0, turn=None) -> float:
    """ENU course [rad] of a GNSS track ``xy`` (N, 2+) [m] at ``t`` (N,) at time ``t_at``, for the initial
    heading of a vehicle that drives along its forward axis: the direction of its displacement over the
    ``window`` [s] centred on ``t_at`` (ends interpolated). With ``turn`` = (times (M,), yaw (M,) [rad]), the
    vehicle's yaw turned as the gyro integrates it, each step between fixes is first rotated back by the
    turn from ``t_at`` to its middle, so a curved track over a long window still gives the course at
    ``t_at``: sum_k Rz(psi(t_at) - psi(tau_k)) (x_{k+1} - x_k). InputError when that sum is below 0.1 m."""
    t = as_vector(t, "t")
    xy = as_matrix(xy, "xy", (t.shape[0], None))
    ends = [t_at - 0.5 * window, t_at + 0.5 * window]
    if ends[0] < t[0] or ends[1] > t[-1]:
        raise InputError(f"course_at: the window around t_at = {t_at} must lie within the track")
    inside = (t > ends[0]) & (t < ends[1])
    times = np.concatenate([[ends[0]], t[inside], [ends[1]]])
    p = np.column_stack([np.interp(times, t, xy[:, i]) for i in range(2)])
    step = np.diff(p, axis=0)
    if turn is not None:
        t_turn, yaw = as_vector(turn[0], "turn times"), as_vector(turn[1], "turn yaw", len(turn[0]))
        a = np.interp(t_at, t_turn, yaw) - np.interp(0.5 * (times[1:] + times[:-1]), t_turn, yaw)
        c, s = np.cos(a), np.sin(a)
        step = np.column_stack([c * step[:, 0] - s * step[:, 1], s * step[:, 0] + c * step[:, 1]])
    d = step.sum(axis=0)
    if np.hypot(*d) < 0.1:
        raise InputError(f"course_at: the track moves {np.hypot(*d):.3f} m in the window: no course")
    return float(np.arctan2(d[1], d[0]))


def heading_from_yaw(yaw):
    """True heading (clockwise from north) of an ENU yaw (counter-clockwise from east), wrapped; and back."""
    return np.mod(0.5 * np.pi - np.asarray(yaw, dtype=float) + np.pi, 2 * np.pi) - np.pi


def stationary(gyro, accel, window: int, gyro_tol: float, accel_tol: float) -> np.ndarray:
    """Mask (N,) of samples at rest: over a centred ``window`` of samples the gyro norm's mean is below
    ``gyro_tol`` [rad/s] and the specific force norm's standard deviation below ``accel_tol`` [m/s^2].

    ``gyro`` should be bias-corrected; a moving vehicle shakes its accelerometers and turns its gyros."""
    gyro = as_matrix(gyro, "gyro", (None, 3))
    accel = as_matrix(accel, "accel", (gyro.shape[0], 3))
    if window < 2:
        raise InputError(f"window must be at least 2 samples, got {window}")
    w = np.linalg.norm(gyro, axis=1)
    a = np.linalg.norm(accel, axis=1)
    mean_w = _moving_mean(w, window)
    var_a = np.maximum(_moving_mean(a * a, window) - _moving_mean(a, window) ** 2, 0.0)
    return (mean_w < gyro_tol) & (np.sqrt(var_a) < accel_tol)


def _moving_mean(x: np.ndarray, window: int) -> np.ndarray:
    c = np.concatenate([[0.0], np.cumsum(x)])
    n = x.shape[0]
    lo = np.clip(np.arange(n) - window // 2, 0, n)
    hi = np.clip(lo + window, 0, n)
    return (c[hi] - c[lo]) / np.maximum(hi - lo, 1)


def so3_angle(R_a, R_b) -> np.ndarray:
    """The angle [rad] of the rotation R_a R_b^T between two attitudes (..., 3, 3)."""
    return np.linalg.norm(so3.log(np.asarray(R_a) @ np.swapaxes(np.asarray(R_b), -1, -2)), axis=-1)
