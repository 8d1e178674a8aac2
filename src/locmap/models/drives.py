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
from ..geometry.angles import wrap
from .motion import Unicycle, batch_vector, wrap_heading

__all__ = [
    "Ackermann",
    "AckermannRedundant",
    "DifferentialDrive",
    "Mecanum",
    "OmniThree",
    "Synchro",
    "Tricycle",
    "holonomic_jacobians",
    "holonomic_update",
]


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
        w = batch_vector(wheels, "wheels", 2)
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
        b = batch_vector(body, "body", 2)
        c_l, c_r = self.wheel_scales
        half_turn = 0.5 * self.actual_wheel_base * b[..., 1]
        return np.stack([(b[..., 0] - half_turn) / c_l, (b[..., 0] + half_turn) / c_r], axis=-1)

    def wheels_from_ticks(self, ticks) -> np.ndarray:
        """Wheel travels [m] (..., 2) from tick increments ``[left, right]`` (..., 2): 2 pi r / tpr."""
        if self.wheel_radius is None or self.ticks_per_rev is None:
            raise InputError("wheels_from_ticks needs the drive's wheel_radius and ticks_per_rev")
        t = batch_vector(ticks, "ticks", 2)
        return t * (2.0 * np.pi * self.wheel_radius / self.ticks_per_rev)

    def input_noise(
        self, u, k_left: float = 1e-4, k_right: float | None = None, floor: float = 0.0
    ) -> np.ndarray:
        """Covariance ``(..., 2, 2)`` of wheel travels ``u`` (..., 2): diag(k_L |d_L|, k_R |d_R|) [m^2].

        The classic odometry model: each wheel's travel error variance grows in proportion to its travel, the
        two wheels independent. k [m^2/m]; ``k_right`` defaults to ``k_left``; ``floor`` [m^2] bounds each
        variance from below.
        """
        w = batch_vector(u, "u", 2)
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


@dataclass(frozen=True)
class Ackermann(_IncrementDrive):
    """A car: rear axle driven, front wheels steered; input ``u = [d_enc, steering]`` [m, rad].

    The pose is the rear-axle midpoint. One wheel encoder on the rear axle, ``encoder_offset`` H [m] to the
    left of the centreline (negative: right; 0: a centre encoder), reports d_enc; ``steering`` is the virtual
    middle front wheel's angle phi (positive left). On a turn of curvature kappa = tan(phi) / L the encoder
    wheel travels (1 - H kappa) times the centreline, so ds = d_enc / (1 - H tan(phi) / L) and
    dtheta = ds tan(phi) / L (12.20), L = ``wheelbase`` [m]. ``from_velocity(v, phi, dt)`` makes ``u`` from
    a speed and steering held for dt (Victoria Park's logs).
    """

    wheelbase: float
    encoder_offset: float = 0.0
    max_steering: float = 1.2
    exact: bool = True

    def __post_init__(self):
        _positive(self.wheelbase, "wheelbase")
        _positive(self.max_steering, "max_steering")
        if not np.isfinite(self.encoder_offset):
            raise InputError(f"encoder_offset must be finite, got {self.encoder_offset!r}")

    def forward(self, u) -> np.ndarray:
        """Body increments ``[ds, dtheta]`` (..., 2) of the rear-axle midpoint from ``[d_enc, steering]``."""
        u = batch_vector(u, "u", 2)
        kappa = np.tan(u[..., 1]) / self.wheelbase
        ds = u[..., 0] / (1.0 - self.encoder_offset * kappa)
        return np.stack([ds, ds * kappa], axis=-1)

    def forward_jacobian(self, u) -> np.ndarray:
        """d[ds, dtheta]/d[d_enc, steering] ``(..., 2, 2)``."""
        u = batch_vector(u, "u", 2)
        L, H = self.wheelbase, self.encoder_offset
        kappa = np.tan(u[..., 1]) / L
        dkappa = 1.0 / (L * np.cos(u[..., 1]) ** 2)
        scale = 1.0 / (1.0 - H * kappa)
        ds = u[..., 0] * scale
        dds_dphi = u[..., 0] * H * dkappa * scale**2
        J = np.empty(u.shape[:-1] + (2, 2))
        J[..., 0, 0] = scale
        J[..., 0, 1] = dds_dphi
        J[..., 1, 0] = scale * kappa
        J[..., 1, 1] = dds_dphi * kappa + ds * dkappa
        return J

    def inverse(self, body) -> np.ndarray:
        """``[d_enc, steering]`` (..., 2) giving body increments ``[ds, dtheta]`` (ds != 0; |phi| < pi/2)."""
        b = batch_vector(body, "body", 2)
        if np.any(b[..., 0] == 0.0):
            raise InputError("Ackermann.inverse needs ds != 0: a car cannot turn on the spot")
        kappa = b[..., 1] / b[..., 0]
        return np.stack(
            [b[..., 0] * (1.0 - self.encoder_offset * kappa), np.arctan(kappa * self.wheelbase)], -1
        )

    def from_velocity(self, speed, steering, dt) -> np.ndarray:
        """Inputs ``[speed dt, steering]`` (..., 2): encoder speed [m/s] and steering [rad] held dt [s]."""
        speed, steering, dt = np.broadcast_arrays(
            *(np.asarray(a, dtype=float) for a in (speed, steering, dt))
        )
        return np.stack([speed * dt, np.clip(steering, -self.max_steering, self.max_steering)], axis=-1)

    def input_noise(self, u, k: float = 1e-3, steering_std: float = 0.01, floor: float = 1e-12) -> np.ndarray:
        """Covariance ``(..., 2, 2)`` of ``[d_enc, steering]``: diag(max(k |d_enc|, floor), steering_std^2).

        k [m^2/m], steering_std [rad] per step.
        """
        u = batch_vector(u, "u", 2)
        _non_negative(k, "k")
        _non_negative(steering_std, "steering_std")
        U = np.zeros(u.shape[:-1] + (2, 2))
        U[..., 0, 0] = np.maximum(k * np.abs(u[..., 0]), floor)
        U[..., 1, 1] = steering_std**2
        return U


@dataclass(frozen=True)
class AckermannRedundant(_IncrementDrive):
    """A car with encoders on both rear wheels and on the steering: ``u = [d_left, d_right, steering]``.

    Two estimates of the turn exist: from the rear wheels, dtheta_w = (d_R - d_L) / T (12.19b) with
    ds = (d_L + d_R) / 2 (12.19a), T = ``track`` [m], and from the steering, dtheta_s = ds tan(phi) / L
    (12.20). The third encoder is redundant; the body increment takes the minimum-variance blend
    dtheta = w dtheta_w + (1 - w) dtheta_s with w = var_s / (var_w + var_s), the variances from the wheel
    noise ``k`` [m^2/m] per metre of travel and the steering noise ``steering_std`` [rad] (fixed constants
    of the drive, so forward stays a smooth function of u). The blend's variance is below either one's.
    """

    wheelbase: float
    track: float
    k: float = 1e-3
    steering_std: float = 0.01
    nominal_step: float = 0.1
    exact: bool = True

    def __post_init__(self):
        for name in ("wheelbase", "track", "nominal_step"):
            _positive(getattr(self, name), name)
        _non_negative(self.k, "k")
        _non_negative(self.steering_std, "steering_std")

    @property
    def weight(self) -> float:
        """w of the wheel-based turn, at a straight step of ``nominal_step`` [m]."""
        d = self.nominal_step
        var_w = 2.0 * self.k * d / self.track**2
        var_s = (d * self.steering_std / self.wheelbase) ** 2
        return var_s / (var_w + var_s) if var_w + var_s > 0 else 0.5

    def forward(self, u) -> np.ndarray:
        """Body increments ``[ds, dtheta]`` (..., 2) from ``[d_left, d_right, steering]`` (..., 3)."""
        u = batch_vector(u, "u", 3)
        ds = 0.5 * (u[..., 0] + u[..., 1])
        w = self.weight
        turn = w * (u[..., 1] - u[..., 0]) / self.track + (1.0 - w) * ds * np.tan(u[..., 2]) / self.wheelbase
        return np.stack([ds, turn], axis=-1)

    def forward_jacobian(self, u) -> np.ndarray:
        """d[ds, dtheta]/d[d_left, d_right, steering] ``(..., 2, 3)``."""
        u = batch_vector(u, "u", 3)
        w, T, L = self.weight, self.track, self.wheelbase
        ds = 0.5 * (u[..., 0] + u[..., 1])
        tan = np.tan(u[..., 2])
        J = np.empty(u.shape[:-1] + (2, 3))
        J[..., 0, 0] = J[..., 0, 1] = 0.5
        J[..., 0, 2] = 0.0
        J[..., 1, 0] = -w / T + 0.5 * (1.0 - w) * tan / L
        J[..., 1, 1] = w / T + 0.5 * (1.0 - w) * tan / L
        J[..., 1, 2] = (1.0 - w) * ds / (L * np.cos(u[..., 2]) ** 2)
        return J

    def inverse(self, body) -> np.ndarray:
        """Consistent readings ``[d_left, d_right, steering]`` (..., 3) for ``[ds, dtheta]``, ds != 0."""
        b = batch_vector(body, "body", 2)
        if np.any(b[..., 0] == 0.0):
            raise InputError("AckermannRedundant.inverse needs ds != 0")
        half = 0.5 * self.track * b[..., 1]
        phi = np.arctan(self.wheelbase * b[..., 1] / b[..., 0])
        return np.stack([b[..., 0] - half, b[..., 0] + half, phi], axis=-1)

    def input_noise(self, u, floor: float = 1e-12) -> np.ndarray:
        """Covariance ``(..., 3, 3)``: diag(k |d_L|, k |d_R|, steering_std^2), wheel variances >= floor."""
        u = batch_vector(u, "u", 3)
        U = np.zeros(u.shape[:-1] + (3, 3))
        U[..., 0, 0] = np.maximum(self.k * np.abs(u[..., 0]), floor)
        U[..., 1, 1] = np.maximum(self.k * np.abs(u[..., 1]), floor)
        U[..., 2, 2] = self.steering_std**2
        return U


@dataclass(frozen=True)
class Tricycle(_IncrementDrive):
    """One steered, driven front wheel ``wheelbase`` L [m] ahead of a passive rear axle; ``u = [d_f, alpha]``.

    The front wheel's encoder reports its travel d_f [m] and the steering encoder its angle alpha [rad]. The
    rear-axle midpoint moves by ds = d_f cos(alpha), dtheta = d_f sin(alpha) / L; the same form as Ackermann
    steering, as the chapter says, with the front wheel's travel in place of the rear's.
    """

    wheelbase: float
    exact: bool = True

    def __post_init__(self):
        _positive(self.wheelbase, "wheelbase")

    def forward(self, u) -> np.ndarray:
        """Body increments ``[ds, dtheta]`` (..., 2) from ``[d_front, alpha]`` (..., 2)."""
        u = batch_vector(u, "u", 2)
        return np.stack([u[..., 0] * np.cos(u[..., 1]), u[..., 0] * np.sin(u[..., 1]) / self.wheelbase], -1)

    def forward_jacobian(self, u) -> np.ndarray:
        """d[ds, dtheta]/d[d_front, alpha] ``(..., 2, 2)``."""
        u = batch_vector(u, "u", 2)
        c, s = np.cos(u[..., 1]), np.sin(u[..., 1])
        J = np.empty(u.shape[:-1] + (2, 2))
        J[..., 0, 0], J[..., 0, 1] = c, -u[..., 0] * s
        J[..., 1, 0], J[..., 1, 1] = s / self.wheelbase, u[..., 0] * c / self.wheelbase
        return J

    def inverse(self, body) -> np.ndarray:
        """``[d_front, alpha]`` (..., 2) for ``[ds, dtheta]``: d_f = hypot(ds, L dtheta), alpha = atan2(.)."""
        b = batch_vector(body, "body", 2)
        turn = self.wheelbase * b[..., 1]
        sign = np.where(b[..., 0] < 0, -1.0, 1.0)
        return np.stack([sign * np.hypot(b[..., 0], turn), np.arctan2(sign * turn, sign * b[..., 0])], -1)

    def from_velocity(self, speed, steering, dt) -> np.ndarray:
        """Inputs ``[speed dt, steering]`` from a front-wheel speed [m/s] and angle [rad] held dt [s]."""
        speed, steering, dt = np.broadcast_arrays(
            *(np.asarray(a, dtype=float) for a in (speed, steering, dt))
        )
        return np.stack([speed * dt, steering], axis=-1)

    def input_noise(self, u, k: float = 1e-3, steering_std: float = 0.01, floor: float = 1e-12) -> np.ndarray:
        """Covariance ``(..., 2, 2)`` of ``[d_front, alpha]``: diag(max(k |d_f|, floor), steering_std^2)."""
        return Ackermann(1.0).input_noise(u, k, steering_std, floor)


@dataclass(frozen=True)
class Synchro(_IncrementDrive):
    """Synchro drive: all wheels driven and steered together; ``u = [d_drive, d_steer]`` [m, rad].

    The drive encoder gives the travel, ds = d_drive (12.21), and the steering encoder the heading change of
    the turret, dtheta = d_steer (12.22). ``input_noise`` grows with each: a random walk in both.
    """

    exact: bool = True

    def forward(self, u) -> np.ndarray:
        """Body increments ``[ds, dtheta]`` = u (..., 2)."""
        return batch_vector(u, "u", 2).copy()

    def forward_jacobian(self, u=None) -> np.ndarray:
        """The identity ``(2, 2)``."""
        return np.eye(2)

    def inverse(self, body) -> np.ndarray:
        """u = body (..., 2)."""
        return batch_vector(body, "body", 2).copy()

    def input_noise(
        self, u, k_drive: float = 1e-3, k_steer: float = 1e-4, floor: float = 1e-12
    ) -> np.ndarray:
        """diag(k_drive |d_drive|, k_steer |d_steer|) ``(..., 2, 2)`` [m^2, rad^2], each >= ``floor``."""
        u = batch_vector(u, "u", 2)
        _non_negative(k_drive, "k_drive")
        _non_negative(k_steer, "k_steer")
        U = np.zeros(u.shape[:-1] + (2, 2))
        U[..., 0, 0] = np.maximum(k_drive * np.abs(u[..., 0]), floor)
        U[..., 1, 1] = np.maximum(k_steer * np.abs(u[..., 1]), floor)
        return U


class _HolonomicDrive:
    """The pose update of a drive that also moves sideways: body increment ``[dx, dy, dtheta]`` (body frame).

    exact=True integrates a constant body twist over the step: the world displacement is
    R(theta) V(dtheta) [dx, dy] with V(a) = [[sin a / a, -(1 - cos a) / a], [(1 - cos a) / a, sin a / a]]
    (the SE(2) exponential); exact=False rotates [dx, dy] by the midpoint heading theta + dtheta / 2.
    Subclasses give ``wheel_matrix`` W (k, 3), the wheel travels d = W [dx, dy, dtheta]; forward kinematics
    is its (pseudo-)inverse, a linear map, so it turns wheel speeds into body velocities as well.
    """

    exact: bool
    wheel_matrix: np.ndarray

    def forward(self, wheels) -> np.ndarray:
        """Body increments ``[dx, dy, dtheta]`` (..., 3) from wheel travels (..., k): least squares, k > 3."""
        w = batch_vector(wheels, "wheels", self.wheel_matrix.shape[0])
        return w @ self.forward_jacobian().T

    def forward_jacobian(self, wheels=None) -> np.ndarray:
        """d[dx, dy, dtheta]/d wheels ``(3, k)``: the pseudo-inverse of the wheel matrix."""
        return np.linalg.pinv(self.wheel_matrix)

    def inverse(self, body) -> np.ndarray:
        """Wheel travels (..., k) [m] for body increments ``[dx, dy, dtheta]`` (..., 3)."""
        return batch_vector(body, "body", 3) @ self.wheel_matrix.T

    def input_noise(self, u, k: float = 1e-4, floor: float = 1e-12) -> np.ndarray:
        """diag(max(k |d_i|, floor)) ``(..., k, k)``: independent wheels, variance per metre of travel."""
        u = batch_vector(u, "u", self.wheel_matrix.shape[0])
        _non_negative(k, "k")
        return np.maximum(k * np.abs(u), floor)[..., None] * np.eye(u.shape[-1])

    def f(self, x, u) -> np.ndarray:
        """The next pose ``(..., 3)`` from poses ``x`` (..., 3) and wheel travels ``u``."""
        return holonomic_update(x, self.forward(u), self.exact)

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """(F ``(..., 3, 3)``, G ``(..., 3, k)``) with G = df/d[dx, dy, dtheta] @ forward_jacobian."""
        F, G_body = holonomic_jacobians(x, self.forward(u), self.exact)
        return F, G_body @ self.forward_jacobian()

    def normalize(self, x) -> np.ndarray:
        """Poses with the heading wrapped to [-pi, pi)."""
        return wrap_heading(x)


@dataclass(frozen=True)
class OmniThree(_HolonomicDrive):
    """Three omni wheels at ``radius`` R [m] from the centre, at angles ``angles`` [rad] in the body frame.

    Wheel i rolls tangentially: d_i = -sin(g_i) dx + cos(g_i) dy + R dtheta, with wheel travels [m].
    """

    radius: float
    angles: tuple[float, float, float] = (0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0)
    exact: bool = True

    def __post_init__(self):
        _positive(self.radius, "radius")
        g = np.asarray(self.angles, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise InputError(f"angles must be 3 finite numbers, got {self.angles!r}")
        if abs(np.linalg.det(self.wheel_matrix)) < 1e-9:
            raise InputError(f"wheels at angles {self.angles!r} cannot produce every body motion")

    @property
    def wheel_matrix(self) -> np.ndarray:
        """W (3, 3): wheel travels = W [dx, dy, dtheta]."""
        g = np.asarray(self.angles, dtype=float)
        return np.column_stack([-np.sin(g), np.cos(g), np.full(3, self.radius)])


@dataclass(frozen=True)
class Mecanum(_HolonomicDrive):
    """Four mecanum wheels (rollers at 45 degrees, X layout), order front-left, front-right, rear-left,
    rear-right, at +-``half_length`` lx and +-``half_width`` ly [m] from the centre.

    d_FL = dx - dy - (lx + ly) dtheta, d_FR = dx + dy + (lx + ly) dtheta, d_RL = dx + dy - (lx + ly) dtheta,
    d_RR = dx - dy + (lx + ly) dtheta [m]; four wheels for three body coordinates: forward is least squares.
    """

    half_length: float
    half_width: float
    exact: bool = True

    def __post_init__(self):
        _positive(self.half_length, "half_length")
        _positive(self.half_width, "half_width")

    @property
    def wheel_matrix(self) -> np.ndarray:
        """W (4, 3): wheel travels = W [dx, dy, dtheta]."""
        s = self.half_length + self.half_width
        return np.array([[1.0, -1.0, -s], [1.0, 1.0, s], [1.0, 1.0, -s], [1.0, -1.0, s]])


def holonomic_update(x, body, exact: bool = True) -> np.ndarray:
    """Poses ``(..., 3)`` after body-frame increments ``[dx, dy, dtheta]`` (..., 3) from poses ``x``."""
    x = batch_vector(x, "x", 3)
    b = batch_vector(body, "body", 3)
    wx, wy = _body_to_world(x[..., 2], b, exact)
    out = np.empty(np.broadcast_shapes(x.shape, b.shape))
    out[..., 0] = x[..., 0] + wx
    out[..., 1] = x[..., 1] + wy
    out[..., 2] = wrap(x[..., 2] + b[..., 2])
    return out


def holonomic_jacobians(x, body, exact: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(F = df/dx ``(..., 3, 3)``, G = df/d[dx, dy, dtheta] ``(..., 3, 3)``) of ``holonomic_update``."""
    x = batch_vector(x, "x", 3)
    b = batch_vector(body, "body", 3)
    th, a = x[..., 2], b[..., 2]
    wx, wy = _body_to_world(th, b, exact)
    shape = np.broadcast_shapes(x.shape[:-1], b.shape[:-1])
    F = np.zeros(shape + (3, 3))
    F[..., 0, 0] = F[..., 1, 1] = F[..., 2, 2] = 1.0
    F[..., 0, 2], F[..., 1, 2] = -wy, wx
    G = np.zeros(shape + (3, 3))
    if exact:
        s, c, ds, dc = _sinc_terms(a)
        rot = th
    else:
        s, c, ds, dc = np.ones_like(a), np.zeros_like(a), np.zeros_like(a), np.zeros_like(a)
        rot = th + 0.5 * a
    cos, sin = np.cos(rot), np.sin(rot)
    # d/d[dx, dy] of R(rot) V [dx, dy]: R(rot) V
    G[..., 0, 0], G[..., 0, 1] = cos * s - sin * c, -cos * c - sin * s
    G[..., 1, 0], G[..., 1, 1] = sin * s + cos * c, -sin * c + cos * s
    if exact:
        vx = ds * b[..., 0] - dc * b[..., 1]
        vy = dc * b[..., 0] + ds * b[..., 1]
        G[..., 0, 2] = cos * vx - sin * vy
        G[..., 1, 2] = sin * vx + cos * vy
    else:
        G[..., 0, 2], G[..., 1, 2] = -0.5 * wy, 0.5 * wx
    G[..., 2, 2] = 1.0
    return F, G


def _body_to_world(theta, b, exact: bool):
    """World displacement (wx, wy) of body increments ``b`` (..., 3) from heading ``theta``."""
    a = b[..., 2]
    if exact:
        s, c, _, _ = _sinc_terms(a)
        vx, vy = s * b[..., 0] - c * b[..., 1], c * b[..., 0] + s * b[..., 1]
        rot = theta
    else:
        vx, vy = b[..., 0], b[..., 1]
        rot = theta + 0.5 * a
    cos, sin = np.cos(rot), np.sin(rot)
    return cos * vx - sin * vy, sin * vx + cos * vy


def _sinc_terms(a):
    """sin(a)/a, (1 - cos a)/a and their derivatives, with series below |a| = 1e-4."""
    small = np.abs(a) < 1e-4
    z = np.where(small, 1.0, a)
    s = np.where(small, 1.0 - a**2 / 6.0, np.sin(z) / z)
    c = np.where(small, a / 2.0 - a**3 / 24.0, (1.0 - np.cos(z)) / z)
    ds = np.where(small, -a / 3.0 + a**3 / 30.0, (z * np.cos(z) - np.sin(z)) / z**2)
    dc = np.where(small, 0.5 - a**2 / 8.0, (z * np.sin(z) - (1.0 - np.cos(z))) / z**2)
    return s, c, ds, dc


def _non_negative(value, name: str) -> None:
    if not (isinstance(value, int | float | np.floating | np.integer) and np.isfinite(value) and value >= 0):
        raise InputError(f"{name} must be a finite non-negative number, got {value!r}")
