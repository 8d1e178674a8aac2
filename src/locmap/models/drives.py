"""Wheeled-robot drives as motion models: forward and inverse kinematics, pose update, Jacobians, input noise.

Each drive maps its own input ``u`` (wheel travels, encoder ticks, speed and steering, ...) to the body
increment ``[ds, dtheta]`` with ``forward(u)`` and its Jacobian ``forward_jacobian(u)``, and inherits from
``_IncrementDrive`` the pose update ``f(x, u)`` and ``jacobians(x, u) -> (F, G)``, where G is the unicycle's
input Jacobian times the drive's forward Jacobian (chain rule). ``input_noise(u)`` is the covariance of the
drive's own input.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .motion import Unicycle, _batch


class _IncrementDrive:
    """The pose update shared by every drive whose input maps to a body increment [ds, dtheta]."""

    exact: bool

    @property
    def unicycle(self) -> Unicycle:
        return Unicycle(exact=self.exact)

    def f(self, x, u) -> np.ndarray:
        """The next pose ``(..., 3)`` [m, m, rad] from poses ``x`` (..., 3) and drive inputs ``u``."""
        return self.unicycle.f(x, self.forward(u))

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """(F ``(..., 3, 3)``, G ``(..., 3, m)``): G = dF/d[ds, dtheta] @ d[ds, dtheta]/du."""
        F, G_body = self.unicycle.jacobians(x, self.forward(u))
        return F, G_body @ self.forward_jacobian(u)

    def normalize(self, x) -> np.ndarray:
        """Poses with the heading wrapped to [-pi, pi)."""
        return self.unicycle.normalize(x)


@dataclass(frozen=True)
class DifferentialDrive(_IncrementDrive):
    """Two driven wheels on one axle, ``wheel_base`` b [m] apart; input ``u = [d_left, d_right]`` [m].

    ``u`` is the wheel travel the encoders report: wheel rotation times the nominal radius. The body moves by
    (12.18a) ds = (d_R + d_L) / 2 and (12.18b) dtheta = (d_R - d_L) / b.

    Systematic errors (Borenstein's model): ``E_d = D_R / D_L``, the ratio of the actual wheel diameters at
    the nominal mean diameter, and ``E_b = b_actual / b``. With them the actual travels are ``c_L d_L`` and
    ``c_R d_R``, c_L = 2 / (E_d + 1), c_R = 2 E_d / (E_d + 1), and the turn divides by ``E_b b``: a drive with
    E_d, E_b != 1 is the true robot seen through its nominal encoders (the simulator moves the robot with it).
    ``wheel_radius`` [m] and ``ticks_per_rev`` convert encoder ticks to travel.
    """

    wheel_base: float
    wheel_radius: float | None = None
    ticks_per_rev: float | None = None
    E_d: float = 1.0
    E_b: float = 1.0
    exact: bool = True

    def __post_init__(self):
        for name in ("wheel_base", "E_d", "E_b"):
            _positive(getattr(self, name), name)
        for name in ("wheel_radius", "ticks_per_rev"):
            if getattr(self, name) is not None:
                _positive(getattr(self, name), name)

    @property
    def wheel_scales(self) -> tuple[float, float]:
        """(c_L, c_R): actual over nominal travel of the left and right wheel, from E_d."""
        return 2.0 / (self.E_d + 1.0), 2.0 * self.E_d / (self.E_d + 1.0)

    @property
    def actual_wheel_base(self) -> float:
        """E_b * b [m]."""
        return self.E_b * self.wheel_base

    def nominal(self) -> DifferentialDrive:
        """The same drive without systematic errors (E_d = E_b = 1): what a robot believes about itself."""
        return DifferentialDrive(self.wheel_base, self.wheel_radius, self.ticks_per_rev, exact=self.exact)

    def forward(self, wheels) -> np.ndarray:
        """Body increments ``[ds, dtheta]`` (..., 2) from wheel travels ``[d_left, d_right]`` (..., 2).

        (12.18a-b).

        Linear, so it maps wheel speeds [m/s] to body velocities [v, omega] as well.
        """
        w = _batch(wheels, "wheels", 2)
        c_l, c_r = self.wheel_scales
        left, right = c_l * w[..., 0], c_r * w[..., 1]
        return np.stack([0.5 * (right + left), (right - left) / self.actual_wheel_base], axis=-1)

    def forward_jacobian(self, wheels=None) -> np.ndarray:
        """d[ds, dtheta]/d[d_left, d_right], ``(2, 2)`` (constant: the kinematics are linear)."""
        c_l, c_r = self.wheel_scales
        b = self.actual_wheel_base
        return np.array([[0.5 * c_l, 0.5 * c_r], [-c_l / b, c_r / b]])

    def inverse(self, body) -> np.ndarray:
        """Wheel travels ``[d_left, d_right]`` (..., 2) giving body increments ``[ds, dtheta]`` (..., 2)."""
        b = _batch(body, "body", 2)
        c_l, c_r = self.wheel_scales
        half_turn = 0.5 * self.actual_wheel_base * b[..., 1]
        return np.stack([(b[..., 0] - half_turn) / c_l, (b[..., 0] + half_turn) / c_r], axis=-1)

    def wheels_from_ticks(self, ticks) -> np.ndarray:
        """Wheel travels [m] (..., 2) from tick increments ``[left, right]`` (..., 2): 2 pi r / tpr."""
        if self.wheel_radius is None or self.ticks_per_rev is None:
            raise InputError("wheels_from_ticks needs the drive's wheel_radius and ticks_per_rev")
        t = _batch(ticks, "ticks", 2)
        return t * (2.0 * np.pi * self.wheel_radius / self.ticks_per_rev)

    def input_noise(
        self, u, k_left: float = 1e-4, k_right: float | None = None, floor: float = 0.0
    ) -> np.ndarray:
        """Covariance ``(..., 2, 2)`` of wheel travels ``u`` (..., 2): diag(k_L |d_L|, k_R |d_R|) [m^2].

        The classic odometry model: each wheel's travel error variance grows in proportion to its travel, the
        two wheels independent. k [m^2/m]; ``k_right`` defaults to ``k_left``; ``floor`` [m^2] bounds each
        variance from below.
        """
        w = _batch(u, "u", 2)
        k_right = k_left if k_right is None else k_right
        for name, k in (("k_left", k_left), ("k_right", k_right), ("floor", floor)):
            if not np.isfinite(k) or k < 0:
                raise InputError(f"{name} must be a finite non-negative number, got {k!r}")
        U = np.zeros(w.shape[:-1] + (2, 2))
        U[..., 0, 0] = np.maximum(k_left * np.abs(w[..., 0]), floor)
        U[..., 1, 1] = np.maximum(k_right * np.abs(w[..., 1]), floor)
        return U


def _positive(value, name: str) -> None:
    if not (isinstance(value, int | float | np.floating | np.integer) and np.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a finite positive number, got {value!r}")
