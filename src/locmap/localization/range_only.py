"""Range-only localization against known beacons, with the range sensor calibrated online.

The state augments the planar pose with the range sensor's calibration,

    x = [x, y, theta, s, c]     [m, m, rad, -, m],

and a reading of beacon b is r = s |p - b| + c + v, v ~ N(0, sigma^2): a scale s and an offset c common to
all beacons (radio ranges that read a few percent long). Odometry increments [ds, dtheta] move the pose by
``locmap.models.motion.Unicycle``; s and c are random walks. The same model serves the EKF (analytic
Jacobians, for ``locmap.estimation.ekf``) and the particle filter (vectorized over particles and readings).

Without ground truth the filters start from ``window_fix``: the odometry path of a first window, dead
reckoned in its own frame, is fitted by least squares to the window's ranges (the rigid transform [x0, y0,
theta0] that best explains them, from several starting headings), which gives the heading a single
trilateration cannot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .._checks import as_matrix, as_vector
from ..errors import GeometryError, InputError
from ..estimation.gaussian import Gaussian
from ..geometry.angles import wrap
from ..models.motion import Unicycle

__all__ = [
    "CalibratedRange",
    "CalibratedRangeDrive",
    "STATE_LABELS",
    "WindowFix",
    "initial_belief",
    "range_log_likelihood",
    "window_fix",
]

STATE_LABELS = ("x", "y", "theta", "scale", "offset")
_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class CalibratedRangeDrive:
    """x' = f(x, u) for the augmented state: the unicycle on the pose, random walks on (s, c).

    ``u = [ds, dtheta]`` (odometry increments [m, rad]) or ``[ds, dtheta, n_s, n_c]`` with the walks' draws
    (for the particle filter's sampled inputs).
    """

    base: Unicycle = Unicycle()

    def f(self, x, u) -> np.ndarray:
        """Next state(s) ``(..., 5)`` from states ``(..., 5)`` and inputs ``(..., 2)`` or ``(..., 4)``."""
        x = _state(x)
        u = np.asarray(u, dtype=float)
        if u.shape[-1] not in (2, 4):
            raise InputError(f"u must be (..., 2) or (..., 4), got {u.shape}")
        pose = self.base.f(x[..., :3], u[..., :2])
        cal = x[..., 3:] + (u[..., 2:4] if u.shape[-1] == 4 else 0.0)
        return np.concatenate([pose, np.broadcast_to(cal, pose.shape[:-1] + (2,))], axis=-1)

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """(F ``(5, 5)``, G ``(5, 2)``) at one state ``x`` (5,) and increments ``u`` (2,)."""
        x = _state(x)
        F3, G3 = self.base.jacobians(x[:3], np.asarray(u, dtype=float)[:2])
        F = np.eye(5)
        F[:3, :3] = F3
        G = np.zeros((5, 2))
        G[:3] = G3
        return F, G

    def normalize(self, x) -> np.ndarray:
        """The state(s) with the heading wrapped."""
        out = np.array(x, dtype=float)
        out[..., 2] = wrap(out[..., 2])
        return out


@dataclass(frozen=True)
class CalibratedRange:
    """The reading of one ``beacon`` (2,) [m]: h(x) = s |p - b| + c, shape ``(1,)`` (``(..., 1)`` batched)."""

    beacon: tuple[float, float]

    def h(self, x) -> np.ndarray:
        x = _state(x)
        d = np.hypot(x[..., 0] - self.beacon[0], x[..., 1] - self.beacon[1])
        return (x[..., 3] * d + x[..., 4])[..., None]

    def jacobian(self, x) -> np.ndarray:
        """dh/dx ``(1, 5)`` at one state."""
        x = _state(x)
        dx, dy = x[0] - self.beacon[0], x[1] - self.beacon[1]
        d = math.hypot(dx, dy)
        if d < 1e-9:
            raise GeometryError(f"the state lies on beacon {self.beacon}: the range Jacobian is undefined")
        return np.array([[x[3] * dx / d, x[3] * dy / d, 0.0, d, 1.0]])


def range_log_likelihood(
    states, beacons, ranges, sigma: float, p_outlier: float = 0.0, outlier_density: float = 1.0
) -> np.ndarray:
    """log p(r | x_i) ``(P,)`` of M independent readings ``ranges (M,)`` of ``beacons (M, 2)``.

    Each reading is N(s_i |p_i - b_j| + c_i, sigma^2), or with probability ``p_outlier`` an outlier of
    density ``outlier_density`` [1/m]. All P x M pairs at once.
    """
    x = _state(states)
    b = as_matrix(beacons, "beacons", (None, 2))
    r = as_vector(ranges, "ranges", b.shape[0])
    if not sigma > 0:
        raise InputError(f"sigma must be positive, got {sigma!r}")
    if not 0.0 <= p_outlier < 1.0:
        raise InputError(f"p_outlier must lie in [0, 1), got {p_outlier}")
    d = np.hypot(x[:, None, 0] - b[:, 0], x[:, None, 1] - b[:, 1])  # (P, M)
    nu = (r - (x[:, None, 3] * d + x[:, None, 4])) / sigma
    ll = -0.5 * nu * nu - (math.log(sigma) + 0.5 * _LOG_2PI)
    if p_outlier > 0.0:
        ll = np.logaddexp(ll + math.log1p(-p_outlier), math.log(p_outlier * outlier_density))
    return ll.sum(axis=1)


@dataclass(frozen=True)
class WindowFix:
    """The pose at the window's start and the range scale ``x (4,)`` [m, m, rad, -], their covariance ``cov
    (4, 4)``, the RMS of the range residuals ``rms`` [m] and the number of readings ``count`` it rests on."""

    x: np.ndarray
    cov: np.ndarray
    rms: float
    count: int


def window_fix(path, ranges, beacons, sigma: float, headings: int = 12, loss_scale: float = 2.0) -> WindowFix:
    """The pose at the start of a window from its dead-reckoned ``path (K, 3)`` (odometry frame, starting at
    the origin, one row per reading) and its ``ranges (K,)`` to ``beacons (K, 2)``.

    Finds T = [x0, y0, theta0] and the range scale s minimizing sum rho(s |T (+) path_k - b_k| - r_k)
    (soft-L1 loss of scale ``loss_scale`` [m]; the scale matters: ranges a few percent long shift the fix by
    metres), started at the beacons' centroid from ``headings`` evenly spaced headings and s = 1; the best
    cost wins. Covariance sigma^2 (J^T J)^-1 at the solution.
    GeometryError when fewer than 3 distinct beacons or 5 readings are given.
    """
    path = as_matrix(path, "path", (None, 3))
    r = as_vector(ranges, "ranges", path.shape[0])
    b = as_matrix(beacons, "beacons", (path.shape[0], 2))
    if path.shape[0] < 5 or np.unique(b, axis=0).shape[0] < 3:
        raise GeometryError("a window fix needs at least 5 readings of at least 3 distinct beacons")

    def residual(T):
        c, s = math.cos(T[2]), math.sin(T[2])
        px = T[0] + c * path[:, 0] - s * path[:, 1]
        py = T[1] + s * path[:, 0] + c * path[:, 1]
        return T[3] * np.hypot(px - b[:, 0], py - b[:, 1]) - r

    best = None
    for th in np.linspace(-math.pi, math.pi, headings, endpoint=False):
        sol = least_squares(residual, [*b.mean(axis=0), th, 1.0], loss="soft_l1", f_scale=loss_scale)
        if best is None or sol.cost < best.cost:
            best = sol
    J = best.jac
    cov = sigma**2 * np.linalg.pinv(J.T @ J)
    x = np.array([best.x[0], best.x[1], wrap(best.x[2]), best.x[3]])
    return WindowFix(x, cov, float(np.sqrt(np.mean(best.fun**2))), int(path.shape[0]))


def initial_belief(fix: WindowFix, scale_std: float, offset_std: float, inflate: float = 4.0) -> Gaussian:
    """The filter's start from a window fix: pose and scale with ``inflate`` times the fix's covariance (the
    odometry path of the window drifts) plus ``scale_std``^2 on the scale, the offset at 0 with
    ``offset_std``."""
    P = np.zeros((5, 5))
    P[:4, :4] = inflate * fix.cov + np.diag([1e-4, 1e-4, 1e-4, scale_std**2])
    P[4, 4] = offset_std**2
    return Gaussian(np.array([*fix.x, 0.0]), P)


def _state(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] != 5:
        raise InputError(f"x must have shape (..., 5) ({', '.join(STATE_LABELS)}), got {x.shape}")
    return x
