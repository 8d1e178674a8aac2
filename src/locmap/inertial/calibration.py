"""The IMU's clock offset and mounting from the data alone: gravity direction, and the gyro's yaw rate against
the GNSS course rate.

- Gravity: at rest the accelerometers read f^b = -C^T g^n, so the mean specific force over a static window is
  the body's up axis u^b.
- Clock: about the vertical the gyro reads the vehicle's yaw rate u^b . omega^b, and a GNSS track turns at its
  course rate d(course)/dt while it moves; the offset that best correlates the two (grid search, then a
  parabola through the peak) puts the IMU stamps on the receiver's clock.
- Mounting: the vehicle frame (x forward, y left, z up) has z = u^b; its forward axis is the horizontal body
  direction the vehicle moves along. Yaw rate cannot tell it (it is the same about the vertical for any
  mounting yaw), and at a ground vehicle's small accelerations GNSS innovations hardly can; the velocity
  mechanized from rest in the body frame can (``forward_from_rest``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix, as_vector
from ..errors import InputError
from .alignment import static_alignment
from .mechanization import NavState, strapdown
from .navframe import NavFrame

__all__ = [
    "ClockFit",
    "clock_offset",
    "course_rate",
    "forward_from_rest",
    "horizontal_candidates",
    "up_axis",
    "vehicle_axes",
]


@dataclass(frozen=True)
class ClockFit:
    """``offset`` [s] to add to the IMU stamps, the ``correlation`` at it, and the scanned ``offsets``,
    ``correlations`` (for a plot or a check that the peak is unique)."""

    offset: float
    correlation: float
    offsets: np.ndarray
    correlations: np.ndarray


def up_axis(accel_static) -> np.ndarray:
    """The body's up direction (3,), unit: the mean specific force of static samples (N, 3)."""
    f = as_matrix(accel_static, "accel_static", (None, 3)).mean(axis=0)
    norm = np.linalg.norm(f)
    if norm < 1.0:
        raise InputError(f"the static specific force is {norm:.3g} m/s^2: not gravity")
    return f / norm


def course_rate(t, xy, min_speed: float = 0.1, step: float = 0.1, span: float = 1.0):
    """Course rate [rad/s] of a GNSS track ``xy`` (N, 2+) [m ENU] at ``t`` (N,): on a uniform grid of ``step``
    seconds, the velocity is the central difference over ``span`` seconds, the course atan2(v_n, v_e) is
    unwrapped and differenced alike; NaN where the speed is below ``min_speed`` [m/s]. Returns grid, rate."""
    t = as_vector(t, "t")
    xy = as_matrix(xy, "xy", (t.shape[0], None))[:, :2]
    grid = np.arange(t[0] + span, t[-1] - span, step)
    half = span / 2
    pos = lambda s: np.column_stack([np.interp(s, t, xy[:, i]) for i in range(2)])  # noqa: E731
    v = (pos(grid + half) - pos(grid - half)) / span
    course = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    k = max(1, int(round(half / step)))
    rate = np.full(grid.shape, np.nan)
    rate[k:-k] = (course[2 * k :] - course[: -2 * k]) / (2 * k * step)
    slow = np.hypot(v[:, 0], v[:, 1]) < min_speed
    slow[k:-k] |= slow[2 * k :] | slow[: -2 * k]
    rate[slow] = np.nan
    return grid, rate


def clock_offset(t_imu, yaw_rate, t_ref, rate_ref, search: tuple[float, float], step=0.02) -> ClockFit:
    """The offset d in ``search`` (lo, hi) [s] maximizing the correlation of the IMU's ``yaw_rate`` at
    ``t_imu`` + d with ``rate_ref`` at ``t_ref`` (NaN entries skipped). The IMU rate is averaged over the
    reference's grid step first, as the reference's differences are. The scan is coarse (10 ``step``)
    over ``search``, then fine (``step``) within one coarse step of its peak, then a parabola through the
    fine peak; ``offsets`` and ``correlations`` hold both scans, in order of offset."""
    t_imu, yaw_rate = as_vector(t_imu, "t_imu"), as_vector(yaw_rate, "yaw_rate", t_imu.shape[0])
    t_ref = as_vector(t_ref, "t_ref")
    rate_ref = np.asarray(rate_ref, dtype=float)
    if rate_ref.shape != t_ref.shape:
        raise InputError(f"rate_ref must have shape {t_ref.shape}, got {rate_ref.shape}")
    lo, hi = search
    if not hi > lo:
        raise InputError(f"search must be (lo, hi) with hi > lo, got {search}")
    dt_ref = float(np.median(np.diff(t_ref)))
    n = max(1, int(round(dt_ref / float(np.median(np.diff(t_imu))))))
    smooth = np.convolve(yaw_rate, np.ones(n) / n, mode="same")
    ok = np.isfinite(rate_ref)

    def scan(offsets):
        corr = np.full(offsets.shape, np.nan)
        for i, d in enumerate(offsets):
            x = np.interp(t_ref, t_imu + d, smooth, left=np.nan, right=np.nan)
            m = ok & np.isfinite(x)
            if m.sum() > 10:
                corr[i] = np.corrcoef(x[m], rate_ref[m])[0, 1]
        return corr

    coarse = np.arange(lo, hi + 5 * step, 10 * step)
    corr_c = scan(coarse)
    if not np.any(np.isfinite(corr_c)):
        raise InputError("clock_offset: the IMU and the reference do not overlap for any offset searched")
    peak = coarse[int(np.nanargmax(corr_c))]
    fine = np.arange(max(lo, peak - 10 * step), min(hi, peak + 10 * step) + 0.5 * step, step)
    corr = scan(fine)
    i = int(np.nanargmax(corr))
    best = fine[i]
    if 0 < i < len(fine) - 1 and np.all(np.isfinite(corr[i - 1 : i + 2])):
        a, b, c = corr[i - 1 : i + 2]
        denom = a - 2 * b + c
        if denom < 0:
            best += 0.5 * step * (a - c) / denom
    offsets = np.concatenate([coarse, fine])
    order = np.argsort(offsets, kind="stable")
    return ClockFit(float(best), float(corr[i]), offsets[order], np.concatenate([corr_c, corr])[order])


def vehicle_axes(up_b, forward_b) -> np.ndarray:
    """R_body_vehicle (3, 3): columns the vehicle's forward, left and up axes in body coordinates, with up
    ``up_b`` and forward the part of ``forward_b`` orthogonal to it."""
    u = as_vector(up_b, "up_b", 3)
    u = u / np.linalg.norm(u)
    f = as_vector(forward_b, "forward_b", 3)
    f = f - (f @ u) * u
    if np.linalg.norm(f) < 1e-6:
        raise InputError("forward_b must not be parallel to up_b")
    f = f / np.linalg.norm(f)
    return np.column_stack([f, np.cross(u, f), u])


def horizontal_candidates(up_b) -> list[np.ndarray]:
    """The four signed body axes other than the one nearest ``up_b``: the forward-axis candidates."""
    u = as_vector(up_b, "up_b", 3)
    vertical = int(np.argmax(np.abs(u)))
    out = []
    for axis in range(3):
        if axis != vertical:
            for sign in (1.0, -1.0):
                e = np.zeros(3)
                e[axis] = sign
                out.append(e)
    return out


def forward_from_rest(
    gyro, accel, rate: float, n_static: int, frame: NavFrame, search_s=20.0, min_speed=0.2, span_s=1.0
) -> tuple[np.ndarray, float]:
    """The body direction (3,) a vehicle first drives along, from the IMU alone, and the speed [m/s] then.

    Levelled over the first ``n_static`` samples (``static_alignment``, any yaw), the next ``search_s``
    seconds are mechanized from rest; the velocity in the current body frame, C^T v less its part along
    the static up axis, averaged over ``span_s`` seconds from the first moment its speed passes ``min_speed``
    [m/s], points along the forward axis of a vehicle that starts by driving forward without slip. An
    accelerometer bias stays inside the levelled attitude until the vehicle turns, and a gyro bias is
    removed over the static window: over seconds both leave well under ``min_speed``. InputError when the
    speed never passes ``min_speed``."""
    gyro = as_matrix(gyro, "gyro", (None, 3))
    accel = as_matrix(accel, "accel", (gyro.shape[0], 3))
    stop = min(gyro.shape[0], n_static + int(round(search_s * rate)))
    a = static_alignment(gyro[:n_static], accel[:n_static], 0.0, frame)
    up = accel[:n_static].mean(axis=0)
    up /= np.linalg.norm(up)
    k = slice(n_static, stop)
    block = strapdown(NavState(np.zeros(3), np.zeros(3), a.R), gyro[k] - a.bg, accel[k], 1.0 / rate, frame)
    v = np.einsum("kji,kj->ki", block.R, block.v)
    v -= np.outer(v @ up, up)
    fast = np.flatnonzero(np.linalg.norm(v, axis=1) > min_speed)
    if len(fast) == 0:
        raise InputError(f"forward_from_rest: the IMU does not reach {min_speed} m/s within {search_s} s")
    mean = v[fast[0] : fast[0] + max(1, int(round(span_s * rate)))].mean(axis=0)
    speed = float(np.linalg.norm(mean))
    return mean / speed, speed
