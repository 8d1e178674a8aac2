"""Online calibration of commanded velocities and of a range-bearing sensor, as filter states.

Robots that log *commanded* velocities (MR.CLAM) move by something else. Against the Vicon truth
(``evidence/localization_errors.py``) all five robots of Dataset7 act on a command about 0.2 s after it is
logged, drive at the commanded speed when going straight but slower while turning (true/commanded speed 1.0,
0.9, 0.8, 0.6 at |omega| of 0, 0.1, 0.2, 0.45 rad/s: about 1 - 0.85 |omega|), and turn at 0.8-0.9 of the
commanded rate while moving but only 0.5-0.7 when turning in place. The state is augmented with that
calibration,

    x = [x, y, theta, k_v, k_w, b_w, c_v, k_s]     [m, m, rad, -, -, rad/s, s/rad, -]

and a step of length dt driven by the commanded increments u = [ds, dtheta] = [v dt, omega dt] moves the pose
by the unicycle (``locmap.models.motion.Unicycle``) with the actual increments

    ds_a = (k_v - c_v |dtheta| / dt) ds,    dtheta_a = k dtheta + m b_w dt,   k = k_w moving, k_s in place,

(in place: |ds| <= ``SPIN_SPEED`` dt; m = 0 for a robot commanded to stand still, |dtheta| <= STILL_RATE
dt as well: a robot at rest does not turn, and its heading uncertainty must not grow), where k_v, k_w,
c_v, k_s are random walks (slowly varying) and b_w a first-order Gauss-Markov turn-rate error,
b_w' = a b_w + w_b, a = exp(-dt / tau_b), var(w_b) = sigma_b^2 (1 - a^2), stationary std sigma_b. The dead
time is handled outside the model, by shifting the command times or as a state of its own
(``locmap.localization.lag``). ``SensorCalibration`` adds the range
sensor's scale and offset, a bearing bias and the correlated range errors; ``AugmentedStep`` and
``CalibratedReading`` are the motion and measurement models of the whole state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..estimation.gaussian import Gaussian
from ..geometry.angles import wrap
from ..models.motion import Unicycle, wrap_heading

__all__ = [
    "AugmentedStep",
    "CalibratedReading",
    "CalibratedStep",
    "CommandCalibration",
    "LocalReading",
    "N_COMMAND",
    "N_FIXED",
    "N_MARKOV",
    "SENSOR_LABELS",
    "SPIN_SPEED",
    "STATE_LABELS",
    "STILL_RATE",
    "SensorCalibration",
    "calibration_prior",
    "wrap_in_place",
]

STATE_LABELS = ("x", "y", "theta", "k_v", "k_w", "b_w", "c_v", "k_s")
SPIN_SPEED = 0.005  # m/s: a command slower than this turns in place
STILL_RATE = 0.005  # rad/s: a command slower than this and than SPIN_SPEED keeps the robot still


@dataclass(frozen=True)
class CommandCalibration:
    """The calibrated command model's noise: random-walk densities of the scales and the turn-rate error.

    ``scale_walk`` = (q_v, q_w): standard deviations [1/sqrt(s)] of the random walks of k_v (and c_v
    [s/rad]) and of k_w (and k_s);
    ``bias_std`` sigma_b [rad/s] and ``bias_tau`` tau_b [s] of the Gauss-Markov turn-rate error;
    ``lag_walk`` [s/sqrt(s)] the random-walk density of the command lag where it is a state
    (``locmap.localization.lag``).
    """

    scale_walk: tuple[float, float] = (0.002, 0.01)
    bias_std: float = 0.05
    bias_tau: float = 2.0
    lag_walk: float = 0.0

    def __post_init__(self):
        walk = np.asarray(self.scale_walk, dtype=float)
        if walk.shape != (2,) or not np.all(np.isfinite(walk)) or np.any(walk < 0):
            raise InputError(f"scale_walk must be two non-negative numbers, got {self.scale_walk!r}")
        if not (math.isfinite(self.bias_std) and self.bias_std >= 0):
            raise InputError(f"bias_std must be finite and non-negative, got {self.bias_std!r}")
        if not (math.isfinite(self.bias_tau) and self.bias_tau > 0):
            raise InputError(f"bias_tau must be positive, got {self.bias_tau!r}")
        if not (math.isfinite(self.lag_walk) and self.lag_walk >= 0):
            raise InputError(f"lag_walk must be finite and non-negative, got {self.lag_walk!r}")

    def step(self, dt: float) -> CalibratedStep:
        """The motion model of one step of ``dt`` [s] (dt >= 0)."""
        if not dt >= 0.0:
            raise InputError(f"dt must be non-negative, got {dt!r}")
        return CalibratedStep(self, float(dt))

    def Q(self, dt: float) -> np.ndarray:
        """State-space process noise ``(8, 8)`` of one step: the scales' walks and the error's innovation."""
        a = math.exp(-dt / self.bias_tau)
        qv, qw = self.scale_walk[0] ** 2 * dt, self.scale_walk[1] ** 2 * dt
        return np.diag([0.0, 0.0, 0.0, qv, qw, self.bias_std**2 * (1.0 - a * a), qv, qw])


@dataclass(frozen=True)
class CalibratedStep:
    """x' = f(x, u) of one step of ``dt`` for the state of ``STATE_LABELS``; u = commanded [ds, dtheta].

    The regime (moving, turning in place, still) is that of ``nominal`` (2,), the commanded increments, when
    given, else that of ``u``: a UKF that perturbs the command by its input noise must not switch a sigma
    point of an in-place turn to the moving turn scale (the noise on ds of a spin exceeds ``SPIN_SPEED`` dt).
    """

    calibration: CommandCalibration
    dt: float
    nominal: tuple[float, float] | None = None

    def f(self, x, u) -> np.ndarray:
        """Next state(s) ``(..., 8)`` from states ``(..., 8)`` and commanded increments ``u`` (2,) or
        ``(..., 2)`` (e.g. perturbed by input noise, one per sigma point)."""
        x = _state(x)
        u = np.asarray(u, dtype=float)
        out = np.broadcast_to(x, np.broadcast_shapes(x.shape[:-1], u.shape[:-1]) + (8,)).copy()
        ds, dth = self._actual(x, u)
        out[..., :3] = _UNICYCLE.f(x[..., :3], np.stack([ds, dth], axis=-1))
        out[..., 5] = x[..., 5] * self._decay
        return out

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """(F ``(8, 8)``, G ``(8, 2)``) at one state ``x`` (8,) and commanded increments ``u`` (2,)."""
        return self.f_and_jacobians(x, u)[1:]

    def f_and_jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f(x, u) (8,), F (8, 8), G (8, 2)) at one state ``x`` (8,) and command ``u`` (2,), in scalar
        arithmetic (the EKF's per-step call). With the actual increments a = (ds_a, dtheta_a) the pose moves
        by the unicycle arc: chord c ds_a along theta + dtheta_a / 2, c = sin(h) / h, h = dtheta_a / 2
        (series below 1e-4); F and G follow by the chain rule through a, whose derivatives are
        d ds_a = ds d k_v - rate ds d c_v + (k_v - c_v rate) d ds - c_v sign(dtheta) speed d dtheta and
        d dtheta_a = dtheta d k + m dt d b_w + k d dtheta."""
        x0, x1, theta, kv, kw, bw, cv, ks = _state(x).tolist()
        ds, dtheta = np.asarray(u, dtype=float).tolist()
        dt = self.dt
        rate, speed = (abs(dtheta) / dt, ds / dt) if dt > 0 else (0.0, 0.0)
        nds, ndth = (ds, dtheta) if self.nominal is None else self.nominal
        moving = abs(nds) > SPIN_SPEED * dt
        k = kw if moving else ks
        drift = dt if moving or abs(ndth) > STILL_RATE * dt else 0.0  # a robot at rest does not turn
        a_ds, a_dth = (kv - cv * rate) * ds, k * dtheta + bw * drift
        half = 0.5 * a_dth
        if abs(half) < 1e-4:
            c, dc = 1.0 - half * half / 6.0, -half / 3.0
        else:
            sh, ch = math.sin(half), math.cos(half)
            c, dc = sh / half, (half * ch - sh) / (half * half)
        mid = theta + half
        cm, sm = math.cos(mid), math.sin(mid)
        g00, g10 = c * cm, c * sm  # d pose / d ds_a
        g01, g11 = 0.5 * a_ds * (dc * cm - c * sm), 0.5 * a_ds * (dc * sm + c * cm)  # d pose / d dtheta_a
        w, ws = (dtheta, 0.0) if moving else (0.0, dtheta)
        decay = self._decay
        F = _EYE8.copy()
        F[:3, 2:] = (
            (-a_ds * sm * c, g00 * ds, g01 * w, g01 * drift, -g00 * rate * ds, g01 * ws),
            (a_ds * cm * c, g10 * ds, g11 * w, g11 * drift, -g10 * rate * ds, g11 * ws),
            (1.0, 0.0, w, drift, 0.0, ws),
        )
        F[5, 5] = decay
        dv, dw = kv - cv * rate, -cv * math.copysign(1.0, dtheta) * speed
        G = np.zeros((8, 2))
        G[:3] = ((g00 * dv, g00 * dw + g01 * k), (g10 * dv, g10 * dw + g11 * k), (0.0, k))
        pose = (x0 + a_ds * c * cm, x1 + a_ds * c * sm, _wrap(theta + a_dth))
        return np.array((*pose, kv, kw, bw * decay, cv, ks)), F, G

    def normalize(self, x) -> np.ndarray:
        """The state(s) with the heading wrapped."""
        return wrap_heading(x)

    @property
    def _decay(self) -> float:
        return math.exp(-self.dt / self.calibration.bias_tau)

    def _moving(self, u) -> np.ndarray:
        """1.0 where the command (``nominal`` if given, else ``u`` (..., 2)) moves the robot, else 0.0."""
        u = np.asarray(u if self.nominal is None else self.nominal, dtype=float)
        return (np.abs(u[..., 0]) > SPIN_SPEED * self.dt).astype(float)

    def _active(self, u) -> np.ndarray:
        """1.0 where the command moves or turns the robot (m of the turn-rate error), else 0.0."""
        u = np.asarray(u if self.nominal is None else self.nominal, dtype=float)
        return np.maximum(self._moving(u), (np.abs(u[..., 1]) > STILL_RATE * self.dt).astype(float))

    def _actual(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """Actual increments (ds_a, dtheta_a), each ``(...)``, for commands ``u`` (2,) or (..., 2)."""
        rate = np.abs(u[..., 1]) / self.dt if self.dt > 0 else np.zeros(u.shape[:-1])
        k = np.where(self._moving(u) > 0, x[..., 4], x[..., 7])
        ds_a = (x[..., 3] - x[..., 6] * rate) * u[..., 0]
        return ds_a, k * u[..., 1] + x[..., 5] * self.dt * self._active(u)


_UNICYCLE = Unicycle()
_EYE8 = np.eye(8)


def wrap_in_place(x: np.ndarray) -> np.ndarray:
    """The state ``x`` (n,) with its heading x[2] wrapped, in place (a normalize for a fresh array)."""
    x[2] = _wrap(float(x[2]))
    return x


def _wrap(a: float) -> float:
    """A scalar angle wrapped to [-pi, pi) (``geometry.angles.wrap`` without numpy's per-call cost)."""
    r = (a + math.pi) % (2.0 * math.pi) - math.pi
    return r - 2.0 * math.pi if r >= math.pi else r


def _state(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] != 8:
        raise InputError(f"x must have shape (..., 8) ({', '.join(STATE_LABELS)}), got {x.shape}")
    return x


SENSOR_LABELS = ("s_r", "d_r", "o_r", "b_b", "c_r")
N_COMMAND = len(STATE_LABELS)  # pose and command calibration
N_FIXED = N_COMMAND + len(SENSOR_LABELS)  # then one range error per landmark
N_MARKOV = N_FIXED - 2  # the Gauss-Markov errors [b_b, c_r, e_1..e_M] start here


@dataclass(frozen=True)
class SensorCalibration:
    """The range-bearing sensor's calibration states and its correlated range errors.

    A reading of landmark i is z = [(s_r + d_r b^2) r + o_r + c_r + e_i, b + b_b] + white noise, with r, b the
    true range and bearing, s_r, o_r the range scale and offset, d_r [1/rad^2] the range distortion across the
    field of view (random constants, prior means 1, 0, 0 and standard deviations ``scale_std`` [-],
    ``distortion_std`` [1/rad^2], ``offset_std`` [m]) and b_b a bearing error common to all landmarks,
    first-order Gauss-Markov of stationary std ``bearing_bias_std`` [rad] and correlation time
    ``bearing_bias_tau`` [s] (infinite: a random constant). On MR.CLAM Dataset7 the bearing error's half
    structure function grows from its white part (0.006-0.012 rad at 0.3 s) to 0.010-0.032 rad over 80 s
    (``evidence/localization_errors.py``): a slowly varying error that white noise does not describe. On all
    five MR.CLAM robots the relative range error is 0.025-0.05 - (0.44..0.51) b^2, which leaves 0.03-0.06 m
    of the 0.12-0.20 m error std; c_r [m] a range error
    common to all landmarks and e_i [m] one of each landmark, first-order Gauss-Markov (stationary stds
    ``common_std``, ``range_error_std``, correlation times ``common_tau``, ``range_error_tau`` [s]). On
    MR.CLAM (``evidence/localization_errors.py``) the range errors of one landmark correlate at 0.9 over
    0.5 s and 0.6 over 2-5 s, and the median error of the landmarks seen together (std 0.1-0.2 m) at
    0.4-0.65 over 2 s and about 0 over 10 s: the readings are not independent.
    """

    scale_std: float = 0.05
    distortion_std: float = 1.0
    offset_std: float = 0.05
    bearing_bias_std: float = 0.01
    range_error_std: float = 0.15
    range_error_tau: float = 5.0
    common_std: float = 0.0
    common_tau: float = 3.0
    bearing_bias_tau: float = math.inf

    def __post_init__(self):
        names = (
            "scale_std",
            "distortion_std",
            "offset_std",
            "bearing_bias_std",
            "range_error_std",
            "common_std",
        )
        for name in names:
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be finite and non-negative, got {v!r}")
        for name in ("range_error_tau", "common_tau", "bearing_bias_tau"):
            v = getattr(self, name)
            if not (v > 0 and (math.isfinite(v) or name == "bearing_bias_tau")):
                raise InputError(f"{name} must be positive, got {v!r}")

    def prior(self, n_landmarks: int) -> tuple[np.ndarray, np.ndarray]:
        """Prior mean and variances ``(5 + M,)`` of [s_r, d_r, o_r, b_b, c_r, e_1..e_M]."""
        mean = np.zeros(5 + n_landmarks)
        mean[0] = 1.0
        var = np.full(5 + n_landmarks, self.range_error_std**2)
        var[:5] = (
            self.scale_std**2,
            self.distortion_std**2,
            self.offset_std**2,
            self.bearing_bias_std**2,
            self.common_std**2,
        )
        return mean, var

    def taus(self, n_landmarks: int) -> np.ndarray:
        """Correlation times [s] ``(2 + M,)`` of the Gauss-Markov errors [b_b, c_r, e_1..e_M]."""
        tau = np.full(2 + n_landmarks, self.range_error_tau)
        tau[:2] = self.bearing_bias_tau, self.common_tau
        return tau

    def stationary(self, n_landmarks: int) -> np.ndarray:
        """Stationary variances [rad^2, m^2] ``(2 + M,)`` of [b_b, c_r, e_1..e_M]."""
        var = np.full(2 + n_landmarks, self.range_error_std**2)
        var[:2] = self.bearing_bias_std**2, self.common_std**2
        return var

    def decay(self, dt: float, n_landmarks: int) -> np.ndarray:
        """Factors exp(-dt / tau) ``(2 + M,)`` of [b_b, c_r, e_1..e_M] over ``dt`` [s] (1 for a constant)."""
        return np.exp(-dt / self.taus(n_landmarks))

    def q(self, dt: float, n_landmarks: int) -> np.ndarray:
        """Innovation variances ``(2 + M,)`` of [b_b, c_r, e_1..e_M] over ``dt``: sigma^2 (1 - a^2)."""
        a = self.decay(dt, n_landmarks)
        return self.stationary(n_landmarks) * (1.0 - a * a)


@dataclass(frozen=True)
class AugmentedStep:
    """One step of ``dt`` [s] of the full state [STATE_LABELS, SENSOR_LABELS, e_1..e_M] (n = 13 + M).

    The first eight states move by ``CalibratedStep`` (its regime that of ``nominal`` when given), the sensor
    calibration is constant and the Gauss-Markov errors (bearing, range) decay by exp(-dt / tau).
    u = commanded [ds, dtheta].
    """

    command: CommandCalibration
    sensor: SensorCalibration
    dt: float
    nominal: tuple[float, float] | None = None

    def f(self, x, u) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        out = np.array(x)
        out[..., :N_COMMAND] = CalibratedStep(self.command, self.dt, self.nominal).f(x[..., :N_COMMAND], u)
        out[..., N_MARKOV:] *= self.sensor.decay(self.dt, x.shape[-1] - N_FIXED)
        return out

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        n = x.shape[-1]
        F6, G6 = CalibratedStep(self.command, self.dt, self.nominal).jacobians(x[:N_COMMAND], u)
        F = np.eye(n)
        F[:N_COMMAND, :N_COMMAND] = F6
        F[range(N_MARKOV, n), range(N_MARKOV, n)] = self.sensor.decay(self.dt, n - N_FIXED)
        G = np.zeros((n, 2))
        G[:N_COMMAND] = G6
        return F, G

    def Q(self, n: int) -> np.ndarray:
        """Process noise ``(n, n)`` of the step."""
        Q = np.zeros((n, n))
        Q[:N_COMMAND, :N_COMMAND] = self.command.Q(self.dt)
        Q[range(N_MARKOV, n), range(N_MARKOV, n)] = self.sensor.q(self.dt, n - N_FIXED)
        return Q

    def normalize(self, x) -> np.ndarray:
        return wrap_heading(x)


@dataclass(frozen=True)
class CalibratedReading:
    """Range-bearing reading of the landmark at ``xy`` (2,) whose range error is state ``N_FIXED + row``.

    h(x) = [(s_r + d_r b^2) r + o_r + c_r + e_row, wrap(b + b_b)], r and b the range and bearing of the
    landmark from the pose x[:3] (d_r: the range distortion across the camera's field of view). It depends
    on the nine ``states`` (pose, sensor calibration, e_row) only; ``local`` is the same reading as a model
    of those (``locmap.estimation.partitioned``).
    """

    xy: np.ndarray
    row: int

    @property
    def states(self) -> np.ndarray:
        """Indices (9,) of [x, y, theta, s_r, d_r, o_r, b_b, c_r, e_row] in the whole state."""
        return np.array([0, 1, 2, *range(N_COMMAND, N_FIXED), N_FIXED + self.row])

    @property
    def local(self) -> LocalReading:
        return LocalReading(self.xy)

    def h(self, x) -> np.ndarray:
        return self.local.h(np.asarray(x, dtype=float)[..., self.states])

    def jacobian(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        H = np.zeros((2, x.shape[0]))
        H[:, self.states] = self.local.jacobian(x[self.states])
        return H

    def residual(self, z, zhat) -> np.ndarray:
        return self.local.residual(z, zhat)

    def normalize(self, x) -> np.ndarray:
        return wrap_heading(x)


@dataclass(frozen=True)
class LocalReading:
    """``CalibratedReading`` as a model of its nine states s = [x, y, theta, s_r, d_r, o_r, b_b, c_r, e]."""

    xy: np.ndarray

    def h(self, s) -> np.ndarray:
        """Readings ``(..., 2)`` [range, bearing] of sub-states ``(..., 9)``."""
        s = np.asarray(s, dtype=float)
        dx, dy = self.xy[0] - s[..., 0], self.xy[1] - s[..., 1]
        r = np.hypot(dx, dy)
        b = wrap(np.arctan2(dy, dx) - s[..., 2])
        rng = (s[..., 3] + s[..., 4] * b * b) * r + s[..., 5] + s[..., 7] + s[..., 8]
        return np.stack([rng, wrap(b + s[..., 6])], axis=-1)

    def jacobian(self, s) -> np.ndarray:
        return self.h_and_jacobian(s)[1]

    def h_and_jacobian(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(h (2,), H (2, 9)) at one sub-state, in scalar arithmetic: with k = s_r + d_r b^2,
        d range = k d r + 2 d_r b r d b + r d s_r + r b^2 d d_r + d o_r + d c_r + d e,
        d bearing = d b + d b_b, d b = (dy dx_r - dx dy_r) / r^2 - d theta."""
        x0, x1, theta, s_r, d_r, o_r, b_b, c_r, e = np.asarray(s, dtype=float).tolist()
        dx, dy = float(self.xy[0]) - x0, float(self.xy[1]) - x1
        q = dx * dx + dy * dy
        r = math.sqrt(q)
        b = _wrap(math.atan2(dy, dx) - theta)
        k, kb = s_r + d_r * b * b, 2.0 * d_r * b * r
        b0, b1 = dy / q, -dx / q
        H = np.array(
            [
                [-k * dx / r + kb * b0, -k * dy / r + kb * b1, -kb, r, r * b * b, 1.0, 0.0, 1.0, 1.0],
                [b0, b1, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
            ]
        )
        return np.array([k * r + o_r + c_r + e, _wrap(b + b_b)]), H

    def residual(self, z, zhat) -> np.ndarray:
        d = np.asarray(z, dtype=float) - zhat
        d[..., 1] = wrap(d[..., 1])
        return d


def calibration_prior(
    pose: Gaussian,
    sensor: SensorCalibration,
    n_landmarks: int,
    scale_std,
    bias_std: float,
    slowdown,
    spin_scale,
    lag=None,
) -> Gaussian:
    """Prior Gaussian over [STATE_LABELS, SENSOR_LABELS, e_1..e_M] (n = 13 + M): the ``pose`` belief, unit
    speed and turn-rate scales with stds ``scale_std`` (2,), no turn-rate error with std ``bias_std``
    [rad/s], c_v and k_s of mean and std ``slowdown`` (2,) and ``spin_scale`` (2,), and ``sensor.prior``;
    with ``lag`` = (mean, std) [s] the command lag follows as a last state (n = 14 + M)."""
    (sv, sw), (cv, cv_std), (ks, ks_std) = scale_std, slowdown, spin_scale
    sensor_mean, sensor_var = sensor.prior(n_landmarks)
    mean = np.concatenate([pose.mean, [1.0, 1.0, 0.0, cv, ks], sensor_mean])
    var = np.zeros(len(mean))
    var[3:N_COMMAND] = sv * sv, sw * sw, bias_std**2, cv_std**2, ks_std**2
    var[N_COMMAND:] = sensor_var
    if lag is not None:
        mean, var = np.append(mean, lag[0]), np.append(var, lag[1] ** 2)
    cov = np.diag(var)
    cov[:3, :3] = pose.cov
    return Gaussian(mean, cov)
