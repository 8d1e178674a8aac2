"""A loosely coupled error-state EKF for GNSS-aided inertial navigation (15 states, ``errorstate``).

The nominal state (p, v, C_b^n, b_a, b_g) is mechanized at the IMU rate (``mechanization``'s recursion);
the error covariance is propagated every ``cov_step`` seconds with the error model linearized at that
sub-step's mid attitude and mean specific force (Phi, Qd as ``errorstate.discretize``), both compiled
(``kernels``). Each update estimates the error dx = K nu, folds it into the nominal state and
resets it to zero (the reset Jacobian, I - [phi/2 x] on the attitude block, is taken as I). Updates:
GNSS position (with a lever arm) and velocity, the non-holonomic constraint (no lateral or vertical vehicle
velocity) and zero velocity, each with an optional chi-square gate.

With ``record=True`` the filter keeps every covariance epoch (predicted nominal state, the error estimated
at that epoch, P before and after the updates, Phi into it), and ``smooth`` runs the Rauch-Tung-Striebel
recursion over them: at epoch k the error relative to the predicted nominal has filtered mean d_k and
predicted mean 0, so the linear RTS smoother applies unchanged (``estimation.smoother.rts_smooth``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .._checks import as_covariance, as_matrix, as_vector
from ..errors import InputError
from ..estimation.gating import chi2_threshold
from ..estimation.gaussian import UpdateInfo
from ..estimation.smoother import rts_smooth
from ..geometry import so3
from . import errorstate as es
from . import kernels
from .mechanization import GRAVITY_HOLD, NavState
from .navframe import NavFrame

__all__ = ["Epoch", "GnssIns", "ImuNoise", "Track"]


@dataclass(frozen=True)
class ImuNoise:
    """IMU error densities: white noise ``accel_noise`` [m/s/sqrt(s)] (velocity random walk) and
    ``gyro_noise`` [rad/sqrt(s)] (angle random walk); bias driving noise ``accel_bias_walk`` [m/s^2/sqrt(s)]
    and ``gyro_bias_walk`` [rad/s/sqrt(s)]; bias correlation times ``accel_tau``, ``gyro_tau`` [s]
    (inf: random walk)."""

    accel_noise: float
    gyro_noise: float
    accel_bias_walk: float
    gyro_bias_walk: float
    accel_tau: float = np.inf
    gyro_tau: float = np.inf

    def __post_init__(self):
        for name in (
            "accel_noise",
            "gyro_noise",
            "accel_bias_walk",
            "gyro_bias_walk",
            "accel_tau",
            "gyro_tau",
        ):
            v = float(getattr(self, name))
            if not v > 0:
                raise InputError(f"ImuNoise.{name} must be positive, got {v}")

    @property
    def Qc(self) -> np.ndarray:
        """Continuous white-noise PSD (12, 12) of [n_a, n_g, w_a, w_g]."""
        d = [self.accel_noise, self.gyro_noise, self.accel_bias_walk, self.gyro_bias_walk]
        return np.diag(np.repeat(np.square(d), 3))


@dataclass(frozen=True)
class Epoch:
    """The filter's belief at time ``t``: nominal ``state``, biases ``ba``, ``bg`` (3,), covariance ``P``."""

    t: float
    state: NavState
    ba: np.ndarray
    bg: np.ndarray
    P: np.ndarray


@dataclass(frozen=True)
class Track:
    """A run's beliefs at its covariance epochs: ``t`` (N,), ``p``, ``v`` (N, 3) ENU, ``quat`` (N, 4)
    C_b^n scalar first, ``ba``, ``bg`` (N, 3) body, ``P`` (N, 15, 15) of the error state."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    quat: np.ndarray
    ba: np.ndarray
    bg: np.ndarray
    P: np.ndarray


class GnssIns:
    """The error-state EKF (module docstring). ``P0`` is the (15, 15) error covariance at ``t0``."""

    def __init__(
        self,
        frame: NavFrame,
        state: NavState,
        P0,
        noise: ImuNoise,
        t0: float = 0.0,
        ba=None,
        bg=None,
        cov_step: float = 0.05,
        record: bool = False,
    ):
        if not cov_step > 0:
            raise InputError(f"cov_step must be positive, got {cov_step}")
        self.frame, self.noise, self.cov_step, self.record = frame, noise, float(cov_step), record
        self.state = state
        self.ba = np.zeros(3) if ba is None else as_vector(ba, "ba", 3)
        self.bg = np.zeros(3) if bg is None else as_vector(bg, "bg", 3)
        self.P = as_covariance(P0, "P0", es.N_STATES)
        self.t = float(t0)
        self._gravity = None  # (g, gradient, point) re-expanded once the vehicle has moved GRAVITY_HOLD
        self._w_ie = frame.omega_ie
        self._tau = (float(noise.accel_tau), float(noise.gyro_tau))
        self._q = np.concatenate([np.zeros(3), np.diag(noise.Qc)])  # diag(G Qc G^T), errorstate order
        self._log = {k: [] for k in ("t", "p", "v", "R", "ba", "bg", "d", "Pp", "Pf", "Phi")}
        if record:
            self._open_epoch()

    @property
    def epoch(self) -> Epoch:
        return Epoch(self.t, self.state, self.ba.copy(), self.bg.copy(), self.P.copy())

    def propagate(self, t, gyro, accel) -> None:
        """Mechanize IMU samples stamped ``t`` (N,) [s], each covering the time since the previous one
        (the first since the filter's time), and propagate P every ``cov_step`` seconds."""
        t = as_vector(t, "t")
        self.predict(t, as_matrix(gyro, "gyro", (t.shape[0], 3)), as_matrix(accel, "accel", (t.shape[0], 3)))

    def predict(self, t, gyro, accel) -> None:
        """``propagate`` without the shape checks, for arrays (N,), (N, 3), (N, 3) of floats."""
        if t.shape[0] == 0:
            return
        s = self.state
        if self._gravity is None or np.abs(s.p - self._gravity[2]).max() > GRAVITY_HOLD:
            self._gravity = self.frame.gravity_expansion(s.p)
        last, p, v, R, Ps, Phis, ba, bg, R_end = kernels.propagate(
            s.p, s.v, s.R, self.P, self.ba, self.bg, self.t, t, gyro, accel, self._w_ie, *self._gravity,
            self.cov_step, self._q, *self._tau,
        )  # fmt: skip
        if len(last) == 0:
            raise InputError(f"IMU stamps must increase past the filter time {self.t}")
        self.P = Ps[-1]
        if self.record:
            self._append(t[last], p, v, R, ba, bg, np.zeros((len(last), es.N_STATES)), Ps, Ps.copy(), Phis)
        self.ba, self.bg = ba[-1], bg[-1]
        self.t = float(t[-1])
        self.state = NavState._trusted(p[-1], v[-1], R_end)

    def update(self, residual, H, R, gate: float | None = None) -> UpdateInfo:
        """The EKF update with innovation ``residual`` = z - h(x_hat) (k,), Jacobian ``H`` (k, 15) and
        noise ``R`` (k, k); Joseph-form covariance (``kernels.joseph_update``). ``gate``: chi-square
        probability (None: accept all)."""
        dx, P, S, K, nis, logdet = kernels.joseph_update(self.P, H, R, residual)
        k = residual.shape[0]
        loglik = -0.5 * (nis + logdet + k * np.log(2 * np.pi))
        accepted = gate is None or nis <= _gate(gate, k)
        if accepted:
            self.P = P
            self.state, self.ba, self.bg = es.inject(self.state, self.ba, self.bg, dx)
            if self.record:
                self._log["d"][-1][-1] += dx
                self._log["Pf"][-1][-1] = P
        return UpdateInfo._trusted(residual, S, K, float(nis), float(loglik), accepted)

    def update_position(self, z, R, lever=None, gate: float | None = None) -> UpdateInfo:
        """A GNSS fix ``z`` (3,) [m ENU] of the antenna at ``lever`` (body, None: 0); noise ``R`` (3, 3)."""
        h, H = es.position(self.state, _lever(lever))
        return self.update(np.asarray(z, dtype=float) - h, H, R, gate)

    def update_velocity(self, z, R, gyro, lever=None, gate: float | None = None) -> UpdateInfo:
        """A GNSS velocity ``z`` (3,) [m/s ENU] of the antenna at ``lever``; ``gyro`` the raw rate (3,)."""
        omega = np.asarray(gyro, dtype=float) - self.bg
        h, H = es.velocity(self.state, _lever(lever), omega)
        return self.update(np.asarray(z, dtype=float) - h, H, R, gate)

    def update_nhc(
        self, std: float, R_body_vehicle=None, rows=(1, 2), gate: float | None = None
    ) -> UpdateInfo:
        """Non-holonomic constraint: velocity components ``rows`` (1 lateral, 2 vertical) are 0 (+- ``std``
        m/s) in the vehicle frame, whose axes are R_body_vehicle's columns in the body frame (None: body)."""
        R_bv = np.eye(3) if R_body_vehicle is None else R_body_vehicle
        if not (isinstance(R_bv, np.ndarray) and R_bv.shape == (3, 3)):
            R_bv = as_matrix(R_body_vehicle, "R_body_vehicle", (3, 3))
        h, H = es.body_velocity(self.state, R_bv, rows)
        return self.update(-h, H, std**2 * np.eye(len(h)), gate)

    def update_zupt(self, std: float) -> UpdateInfo:
        """Zero-velocity update: v = 0 (+- ``std`` m/s) while the vehicle stands still."""
        H = np.zeros((3, es.N_STATES))
        H[:, es.V] = np.eye(3)
        return self.update(-self.state.v, H, std**2 * np.eye(3))

    def track(self) -> Track:
        """The filtered beliefs at every recorded epoch (after that epoch's updates)."""
        log = self._need_record()
        return self._track(np.concatenate(log["d"]), np.concatenate(log["Pf"]))

    def smooth(self) -> Track:
        """The RTS-smoothed beliefs at every recorded epoch, given all updates of the run."""
        log = self._need_record()
        d = np.concatenate(log["d"])
        e, Ps = rts_smooth(
            d,
            *(np.concatenate(log[k]) for k in ("Pf",)),
            np.zeros_like(d),
            *(np.concatenate(log[k]) for k in ("Pp", "Phi")),
        )
        return self._track(e, Ps)

    def _track(self, dx, P) -> Track:
        log = self._log
        p, v, R, ba, bg = es.inject_all(*(np.concatenate(log[k]) for k in ("p", "v", "R", "ba", "bg")), dx)
        return Track(np.concatenate(log["t"]), p, v, so3.matrix_to_quat(R), ba, bg, P)

    def _need_record(self) -> dict:
        if not self.record:
            raise InputError("the filter kept no epochs: construct it with record=True")
        return self._log

    def _open_epoch(self) -> None:
        """The first recorded epoch: the initial belief (Phi into it: I)."""
        one = lambda x: np.array(x, dtype=float)[None]  # noqa: E731
        P, state = one(self.P), self.state
        d, Phi = np.zeros((1, es.N_STATES)), one(np.eye(es.N_STATES))
        self._append(
            one(self.t),
            one(state.p),
            one(state.v),
            one(state.R),
            one(self.ba),
            one(self.bg),
            d,
            P,
            P.copy(),
            Phi,
        )

    def _append(self, *chunks) -> None:
        """Record a block's epochs (arrays with one row per epoch, in ``_log``'s key order)."""
        for key, chunk in zip(self._log, chunks, strict=True):
            self._log[key].append(chunk)


def _lever(lever) -> np.ndarray:
    return np.zeros(3) if lever is None else as_vector(lever, "lever", 3)


@lru_cache(maxsize=64)
def _gate(probability: float, dof: int) -> float:
    return chi2_threshold(probability, dof)
