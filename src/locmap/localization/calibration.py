"""Online calibration of commanded velocities: a unicycle whose speed and turn-rate scales are filter states.

Robots that log *commanded* velocities (MR.CLAM) move by something else: they turn at only a fraction of the
commanded rate, with a delay, and with errors that persist for seconds. Inflating white input noise cannot
describe that (the errors are correlated in time), so the state is augmented with the calibration

    x = [x, y, theta, k_v, k_w, b_w]     [m, m, rad, -, -, rad/s]

and a step of length dt driven by the commanded increments u = [ds, dtheta] = [v dt, omega dt] moves the pose
by the unicycle (``locmap.models.motion.Unicycle``) with the actual increments

    ds_a = k_v ds,    dtheta_a = k_w dtheta + b_w dt,

where k_v, k_w are random walks (slowly varying scales) and b_w a first-order Gauss-Markov turn-rate error,
b_w' = a b_w + w_b, a = exp(-dt / tau_b), var(w_b) = sigma_b^2 (1 - a^2), stationary std sigma_b.
A dead time of the drive (the robot acts on a command some 0.2 s after it is logged) is handled outside the
model by shifting the command times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..models.motion import Unicycle, wrap_heading

STATE_LABELS = ("x", "y", "theta", "k_v", "k_w", "b_w")


@dataclass(frozen=True)
class CommandCalibration:
    """The calibrated command model's noise: random-walk densities of the scales and the turn-rate error.

    ``scale_walk`` = (q_v, q_w): standard deviations [1/sqrt(s)] of the random walks of k_v and k_w;
    ``bias_std`` sigma_b [rad/s] and ``bias_tau`` tau_b [s] of the Gauss-Markov turn-rate error.
    """

    scale_walk: tuple[float, float] = (0.002, 0.01)
    bias_std: float = 0.05
    bias_tau: float = 2.0

    def __post_init__(self):
        walk = np.asarray(self.scale_walk, dtype=float)
        if walk.shape != (2,) or not np.all(np.isfinite(walk)) or np.any(walk < 0):
            raise InputError(f"scale_walk must be two non-negative numbers, got {self.scale_walk!r}")
        if not (math.isfinite(self.bias_std) and self.bias_std >= 0):
            raise InputError(f"bias_std must be finite and non-negative, got {self.bias_std!r}")
        if not (math.isfinite(self.bias_tau) and self.bias_tau > 0):
            raise InputError(f"bias_tau must be positive, got {self.bias_tau!r}")

    def step(self, dt: float) -> CalibratedStep:
        """The motion model of one step of ``dt`` [s] (dt >= 0)."""
        if not dt >= 0.0:
            raise InputError(f"dt must be non-negative, got {dt!r}")
        return CalibratedStep(self, float(dt))

    def Q(self, dt: float) -> np.ndarray:
        """State-space process noise ``(6, 6)`` of one step: the scales' walks and the error's innovation."""
        a = math.exp(-dt / self.bias_tau)
        q_v, q_w = self.scale_walk
        return np.diag([0.0, 0.0, 0.0, q_v * q_v * dt, q_w * q_w * dt, self.bias_std**2 * (1.0 - a * a)])


@dataclass(frozen=True)
class CalibratedStep:
    """x' = f(x, u) of one step of ``dt`` for the state of ``STATE_LABELS``; u = commanded [ds, dtheta]."""

    calibration: CommandCalibration
    dt: float

    def f(self, x, u) -> np.ndarray:
        """Next state(s) ``(..., 6)`` from states ``(..., 6)`` and commanded increments ``u`` (2,)."""
        x = _state(x)
        u = np.asarray(u, dtype=float)
        out = np.array(x, dtype=float)
        out[..., :3] = _UNICYCLE.f(x[..., :3], self._actual(x, u))
        out[..., 5] = x[..., 5] * self._decay
        return out

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """(F ``(6, 6)``, G ``(6, 2)``) at one state ``x`` (6,) and commanded increments ``u`` (2,)."""
        x = _state(x)
        u = np.asarray(u, dtype=float)
        F3, G3 = _UNICYCLE.jacobians(x[:3], self._actual(x, u))
        F = np.eye(6)
        F[:3, :3] = F3
        F[:3, 3] = G3[:, 0] * u[0]
        F[:3, 4] = G3[:, 1] * u[1]
        F[:3, 5] = G3[:, 1] * self.dt
        F[5, 5] = self._decay
        G = np.zeros((6, 2))
        G[:3, 0] = G3[:, 0] * x[3]
        G[:3, 1] = G3[:, 1] * x[4]
        return F, G

    def normalize(self, x) -> np.ndarray:
        """The state(s) with the heading wrapped."""
        return wrap_heading(x)

    @property
    def _decay(self) -> float:
        return math.exp(-self.dt / self.calibration.bias_tau)

    def _actual(self, x, u) -> np.ndarray:
        """Actual increments [k_v ds, k_w dtheta + b_w dt] ``(..., 2)``."""
        return np.stack([x[..., 3] * u[0], x[..., 4] * u[1] + x[..., 5] * self.dt], axis=-1)


_UNICYCLE = Unicycle()


def _state(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] != 6:
        raise InputError(f"x must have shape (..., 6) ({', '.join(STATE_LABELS)}), got {x.shape}")
    return x
