"""The command dead time as a filter state: held velocity commands that act ``tau`` seconds late.

A robot logs commands (v_j, omega_j) at t_j, each held until the next, and acts on them tau later. Over an
interval [t0, t1] it then moves by the increments

    ds(tau) = S(t1 - tau) - S(t0 - tau),    dtheta(tau) = W(t1 - tau) - W(t0 - tau),

S and W the integrals of the held commands (piecewise linear in time, zero before the first command), whose
derivatives by the lag are the differences of the commands in force at the two ends,

    d ds / d tau = -(v(t1 - tau) - v(t0 - tau)),    d dtheta / d tau = -(omega(t1 - tau) - omega(t0 - tau))

(``HeldCommands``). ``LaggedStep`` appends tau to ``CalibratedStep``'s eight states (a random walk, density
``CommandCalibration.lag_walk``) and drives them by the first-order expansion of the increments about the
lag tau_0 at which they were computed, u(tau) = u(tau_0) + u'(tau_0) (tau - tau_0): exact at tau_0, and
through the chain of steps' Jacobians the pose learns its sensitivity to the lag (a command change of dv
moves the path by -dv tau along the track; a change of turn rate turns the heading by -domega tau), which
the readings then correct: the lag is estimated from the run's own data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_vector
from ..errors import InputError
from ..models.motion import wrap_heading
from .calibration import N_COMMAND, CalibratedStep

__all__ = ["HeldCommands", "LaggedStep"]


class HeldCommands:
    """Velocity commands ``v`` [m/s], ``omega`` [rad/s] logged at times ``t`` (K,) [s], each held until the
    next (the last one for ever, none before the first)."""

    def __init__(self, t, v, omega):
        self.t = as_vector(t, "t")
        self.v, self.omega = as_vector(v, "v"), as_vector(omega, "omega")
        if not (self.v.shape == self.omega.shape == self.t.shape) or len(self.t) == 0:
            raise InputError(f"t, v and omega must have one entry per command, got {len(self.t)} times")
        if np.any(np.diff(self.t) < 0):
            raise InputError("command times t must be non-decreasing")
        d = np.diff(self.t)
        self._S = np.concatenate([[0.0], np.cumsum(self.v[:-1] * d)])
        self._W = np.concatenate([[0.0], np.cumsum(self.omega[:-1] * d)])

    def increments(self, t0, t1, lag: float = 0.0) -> tuple[np.ndarray, ...]:
        """(ds, dtheta, d ds/d lag, d dtheta/d lag), each shaped as ``t0`` and ``t1``: the commanded
        increments over [t0, t1] acting ``lag`` [s] late, and their derivatives by the lag (module doc)."""
        (s0, w0, v0, o0), (s1, w1, v1, o1) = self._at(np.asarray(t0) - lag), self._at(np.asarray(t1) - lag)
        return s1 - s0, w1 - w0, v0 - v1, o0 - o1

    def _at(self, T) -> tuple[np.ndarray, ...]:
        """(S(T), W(T), v(T), omega(T)): the integrals and the commands in force at times ``T``."""
        k = np.searchsorted(self.t, T, side="right") - 1
        inside = k >= 0
        kk = np.maximum(k, 0)
        tau = np.where(inside, T - self.t[kk], 0.0)
        v, w = np.where(inside, self.v[kk], 0.0), np.where(inside, self.omega[kk], 0.0)
        return (
            np.where(inside, self._S[kk], 0.0) + v * tau,
            np.where(inside, self._W[kk], 0.0) + w * tau,
            v,
            w,
        )


@dataclass(frozen=True)
class LaggedStep:
    """``CalibratedStep`` with the lag appended: x' = f(x, u) over x = [STATE_LABELS, tau] (9,).

    ``u`` = [ds, dtheta] are the commanded increments at the lag ``lag0`` [s] and ``rates`` (2,) their
    derivatives by the lag there (``HeldCommands.increments``); the step moves the eight calibrated states by
    u + rates (tau - lag0) and keeps tau (its walk is process noise).
    """

    step: CalibratedStep
    rates: tuple[float, float]
    lag0: float

    def f(self, x, u) -> np.ndarray:
        """Next state(s) ``(..., 9)`` from states ``(..., 9)`` and increments ``u`` (2,) or (..., 2)."""
        x = _lagged(x)
        du = (x[..., N_COMMAND] - self.lag0)[..., None] * np.asarray(self.rates, dtype=float)
        out = np.array(x)
        out[..., :N_COMMAND] = self.step.f(x[..., :N_COMMAND], np.asarray(u, dtype=float) + du)
        return out

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        return self.f_and_jacobians(x, u)[1:]

    def f_and_jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f (9,), F (9, 9), G (9, 2)): ``CalibratedStep``'s, with d f / d tau = G_8 rates."""
        x = _lagged(x)
        rates = np.asarray(self.rates, dtype=float)
        new8, F8, G8 = self.step.f_and_jacobians(x[:N_COMMAND], u + rates * (x[N_COMMAND] - self.lag0))
        F = np.eye(N_COMMAND + 1)
        F[:N_COMMAND, :N_COMMAND] = F8
        F[:N_COMMAND, N_COMMAND] = G8 @ rates
        G = np.zeros((N_COMMAND + 1, 2))
        G[:N_COMMAND] = G8
        return np.append(new8, x[N_COMMAND]), F, G

    def normalize(self, x) -> np.ndarray:
        return wrap_heading(x)


def _lagged(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] != N_COMMAND + 1:
        raise InputError(f"x must have shape (..., {N_COMMAND + 1}) (the calibrated states and the lag)")
    return x
