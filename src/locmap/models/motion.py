"""Planar motion from body increments: the unicycle (dead-reckoning) model.

A pose is ``[x, y, theta]`` [m, m, rad] in the world frame; the input ``u = [ds, dtheta]`` is the distance
travelled along the path [m] and the heading change [rad] over one step. Every drive of
``locmap.models.drives`` maps its wheel or steering increments to this ``u`` and reuses this update.

Noise lives in input space: ``input_noise(u)`` is the covariance U of ``u``, and an estimator propagates it as
``F P F^T + G U G^T`` with ``(F, G) = jacobians(x, u)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry.angles import wrap

__all__ = ["Unicycle", "batch_vector", "velocity_increment", "wrap_heading"]

# Below this |dtheta / 2| the chord factor sin(a)/a and its derivative use their Taylor series.
_SMALL = 1e-4


@dataclass(frozen=True)
class Unicycle:
    """Pose update from increments ``u = [ds, dtheta]``; ``exact`` selects the arc or the midpoint rule.

    exact=True follows the circular arc of length ds and turn dtheta: the chord has length
    ``ds * sin(dtheta/2) / (dtheta/2)`` and points along the midpoint heading ``theta + dtheta/2``; the
    straight-line limit dtheta -> 0 is smooth. exact=False is the chapter's small-angle approximation
    (12.18 with the midpoint heading): x += ds cos(theta + dtheta/2), y += ds sin(theta + dtheta/2).
    Both give theta += dtheta. Over one step they differ by about |ds| dtheta^2 / 24, third order in the step.
    """

    exact: bool = True

    def f(self, x, u) -> np.ndarray:
        """The next pose ``(..., 3)``, heading wrapped, from poses ``x`` (..., 3) and increments ``u``."""
        x = batch_vector(x, "x", 3)
        u = batch_vector(u, "u", 2)
        ds, dth = u[..., 0], u[..., 1]
        chord = ds * self._chord_factor(0.5 * dth)
        mid = x[..., 2] + 0.5 * dth
        out = np.empty(np.broadcast_shapes(x.shape, u.shape[:-1] + (3,)))
        out[..., 0] = x[..., 0] + chord * np.cos(mid)
        out[..., 1] = x[..., 1] + chord * np.sin(mid)
        out[..., 2] = wrap(x[..., 2] + dth)
        return out

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """(F, G) = (df/dx ``(..., 3, 3)``, df/du ``(..., 3, 2)``), analytic, at poses ``x``, inputs ``u``."""
        x = batch_vector(x, "x", 3)
        u = batch_vector(u, "u", 2)
        ds, dth = u[..., 0], u[..., 1]
        half = 0.5 * dth
        c = self._chord_factor(half)
        dc = self._chord_factor_derivative(half)
        mid = x[..., 2] + half
        cos, sin = np.cos(mid), np.sin(mid)
        shape = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        F = np.zeros(shape + (3, 3))
        F[..., 0, 0] = F[..., 1, 1] = F[..., 2, 2] = 1.0
        F[..., 0, 2] = -ds * c * sin
        F[..., 1, 2] = ds * c * cos
        G = np.zeros(shape + (3, 2))
        G[..., 0, 0] = c * cos
        G[..., 1, 0] = c * sin
        G[..., 0, 1] = 0.5 * ds * (dc * cos - c * sin)
        G[..., 1, 1] = 0.5 * ds * (dc * sin + c * cos)
        G[..., 2, 1] = 1.0
        return F, G

    def normalize(self, x) -> np.ndarray:
        """Poses ``(..., 3)`` with the heading wrapped to [-pi, pi)."""
        return wrap_heading(x)

    def input_noise(self, u, alpha=(1e-3, 1e-4, 1e-4, 1e-4), floor=(1e-12, 1e-12)) -> np.ndarray:
        """Covariance ``(..., 2, 2)`` of the increments ``u = [ds, dtheta]`` (..., 2), diagonal.

        ``alpha = (a1, a2, a3, a4)`` keeps the roles of Thrun's odometry model (a1: turn from turn, a2: turn
        from travel, a3: travel from travel, a4: travel from turn) but grows linearly with the magnitudes,
        like a random walk, so the noise accumulated over a path does not depend on how finely it is sampled:
        var(dtheta) = a1 |dtheta| + a2 |ds| [rad^2], var(ds) = a3 |ds| + a4 |dtheta| [m^2]
        (units: a1 rad, a2 rad^2/m, a3 m, a4 m^2/rad). ``floor`` = (min var(ds), min var(dtheta)).
        """
        u = batch_vector(u, "u", 2)
        a1, a2, a3, a4 = _vector(alpha, "alpha", 4)
        f_ds, f_dth = _vector(floor, "floor", 2)
        ads, adth = np.abs(u[..., 0]), np.abs(u[..., 1])
        U = np.zeros(u.shape[:-1] + (2, 2))
        U[..., 0, 0] = np.maximum(a3 * ads + a4 * adth, f_ds)
        U[..., 1, 1] = np.maximum(a1 * adth + a2 * ads, f_dth)
        return U

    def _chord_factor(self, a: np.ndarray) -> np.ndarray:
        """sin(a)/a for the exact arc, 1 for the midpoint rule."""
        if not self.exact:
            return np.ones_like(a)
        return np.sinc(a / np.pi)

    def _chord_factor_derivative(self, a: np.ndarray) -> np.ndarray:
        """d/da sin(a)/a = (a cos a - sin a)/a^2 (series -a/3 + a^3/30 near 0); 0 for the midpoint rule."""
        if not self.exact:
            return np.zeros_like(a)
        small = np.abs(a) < _SMALL
        safe = np.where(small, 1.0, a)
        return np.where(small, -a / 3.0 + a**3 / 30.0, (safe * np.cos(safe) - np.sin(safe)) / safe**2)


def velocity_increment(v, omega, dt) -> np.ndarray:
    """Increments ``[v dt, omega dt]`` ``(..., 2)`` from velocities v [m/s], omega [rad/s] held for dt [s]."""
    v, omega, dt = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (v, omega, dt)))
    return np.stack([v * dt, omega * dt], axis=-1)


def wrap_heading(x) -> np.ndarray:
    """A copy of states ``(..., n)`` that start with a pose [x, y, theta], theta wrapped to [-pi, pi).

    The ``normalize`` of every planar model: it also serves SLAM states, a pose followed by landmarks.
    """
    x = np.array(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] < 3:
        raise InputError(f"x must have shape (..., n) with n >= 3, got {x.shape}")
    x[..., 2] = wrap(x[..., 2])
    return x


def batch_vector(value, name: str, n: int) -> np.ndarray:
    """``value`` as a float array whose last axis has length ``n``; InputError naming ``name`` otherwise."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0 or a.shape[-1] != n:
        raise InputError(f"{name} must have shape (..., {n}), got {a.shape}")
    return a


def _vector(value, name: str, n: int) -> np.ndarray:
    """``value`` (a scalar is repeated) as ``n`` finite non-negative floats; InputError otherwise."""
    a = (
        np.broadcast_to(np.asarray(value, dtype=float), (n,))
        if np.ndim(value) == 0
        else np.asarray(value, float)
    )
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise InputError(f"{name} must be {n} finite non-negative numbers, got {value!r}")
    return a
