"""The linear discrete Kalman filter of the chapter, (12.5)-(12.13), and its steady state (12.40).

The model is the Gauss-Markov system (12.2)-(12.4)::

    x_{k+1} = F x_k + B u_k + w_k,   w_k ~ N(0, Q)
    z_k     = H x_k + v_k,           v_k ~ N(0, R)

``Q`` is the process noise and ``R`` the measurement noise everywhere (Thrun writes them the other way round,
Corke writes V and W). States are ``(n,)``, measurements ``(k,)``, inputs ``(m,)``; ``F`` is ``(n, n)``,
``H`` ``(k, n)``, ``B`` ``(n, m)``.

Two ways in: the pure functions ``predict`` / ``update`` take and return a ``Gaussian`` and validate their
arguments; the ``KalmanFilter`` class holds the model and the current belief and runs lean arithmetic for
hot loops (all checks at construction).
"""

from __future__ import annotations

import operator

import numpy as np
from scipy.linalg import LinAlgError, cho_factor, cho_solve, solve_discrete_are, solve_triangular
from scipy.linalg.lapack import dpotrf, dpotrs

from .._checks import as_matrix, as_noise, as_vector
from ..errors import InputError
from .gating import gate as _inside_gate
from .gaussian import Gaussian, UpdateInfo

__all__ = [
    "FORMS",
    "KalmanFilter",
    "predict",
    "predict_ahead",
    "predict_arrays",
    "steady_state_covariance",
    "update",
    "update_arrays",
]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


FORMS = ("standard", "joseph", "alternative")
_LOG_2PI = float(np.log(2.0 * np.pi))
# KalmanFilter re-symmetrizes P every this many updates: F P F^T leaves a rounding asymmetry that an unstable
# F amplifies step after step; a periodic (P + P^T) / 2 bounds it at a fraction of the per-step cost.
_RESYMMETRIZE_EVERY = 8


def predict(belief: Gaussian, F, Q, B=None, u=None) -> Gaussian:
    """Time update of the recursion (12.5)-(12.8): mean F x + B u, covariance F P F^T + Q.

    ``B`` and ``u`` are optional; without ``u`` there is no control term.
    """
    n = _belief_dim(belief)
    F = as_matrix(F, "F", (n, n))
    Q = as_noise(Q, "Q", n)
    Bu = _control(B, u, n)
    x, P = predict_arrays(belief.mean, belief.cov, F, Q, Bu)
    return Gaussian._trusted(x, P)


def update(belief: Gaussian, z, H, R, form: str = "standard", gate: float | None = None):
    """Measurement update of the recursion (12.5)-(12.8): returns ``(posterior, UpdateInfo)``.

    The innovation is nu = z - H x with covariance S = H P H^T + R (``z`` and ``R`` may be numbers for a
    one-dimensional measurement, as ``Q`` in ``predict`` for a one-dimensional state). ``form`` chooses the
    covariance update:

    - ``"standard"``: K = P H^T S^-1, P+ = (I - K H) P, symmetrized;
    - ``"joseph"``: P+ = (I - K H) P (I - K H)^T + K R K^T, which stays positive semi-definite under rounding;
    - ``"alternative"``: P+ = (P^-1 + H^T R^-1 H)^-1 and the gain by the alternative expression (12.10),
      K = P+ H^T R^-1 (needs a positive definite prior covariance).

    ``gate`` is a chi-square probability (e.g. 0.99): when the NIS lies outside that gate the measurement is
    rejected, the prior is returned unchanged and ``info.accepted`` is False (``info.K`` is then the gain that
    would have been applied). The log-likelihood is log N(nu; 0, S).
    """
    n = _belief_dim(belief)
    H = as_matrix(H, "H", (None, n))
    k = H.shape[0]
    z = as_vector(np.reshape(z, 1) if k == 1 and np.ndim(z) == 0 else z, "z", k)  # a number when k = 1
    R = as_noise(R, "R", k)
    if form not in FORMS:
        raise InputError(f"form must be one of {', '.join(FORMS)}; got {form!r}")
    x, P, info = update_arrays(belief.mean, belief.cov, z, H, R, form, gate)
    if not info.accepted:
        return belief, info
    return Gaussian._trusted(x, P), info


def predict_ahead(belief: Gaussian, F, Q, steps: int, B=None, u=None) -> Gaussian:
    """The ``steps``-ahead prediction (12.12)-(12.13) from a filtered belief, in closed form.

    mean F^m x + sum_j F^(m-1-j) B u_j and covariance F^m P F^mT + sum_j F^j Q F^jT, with m = ``steps``.
    ``u`` is one input ``(m_u,)`` held over all steps, or one per step ``(steps, m_u)`` (row j drives the
    transition from step j to j + 1).
    """
    n = _belief_dim(belief)
    F = as_matrix(F, "F", (n, n))
    Q = as_noise(Q, "Q", n)
    steps = _count(steps, "steps")
    Bu = _control_sequence(B, u, n, steps)
    Phi = np.eye(n)
    Q_sum = np.zeros((n, n))
    Bu_sum = np.zeros(n)
    for j in range(steps):
        Q_sum += Phi @ Q @ Phi.T
        if Bu is not None:
            Bu_sum += Phi @ Bu[steps - 1 - j]
        Phi = F @ Phi
    x = Phi @ belief.mean + Bu_sum
    P = Phi @ belief.cov @ Phi.T + Q_sum
    return Gaussian._trusted(x, _sym(P))


def steady_state_covariance(F, H, Q, R, kind: str = "predicted") -> np.ndarray:
    """The covariance the filter converges to: the stabilizing solution of the Riccati equation (12.40).

    ``kind="predicted"`` returns P = F P F^T - F P H^T (H P H^T + R)^-1 H P F^T + Q (the a-priori covariance,
    solved by ``scipy.linalg.solve_discrete_are``); ``kind="filtered"`` returns the matching a-posteriori
    P - P H^T S^-1 H P. Raises InputError unless (F, H) is detectable (every mode with |lambda| >= 1 is
    observable), (F, Q^1/2) is stabilizable (every such mode is excited by the process noise) and R is
    positive definite.
    """
    F = as_matrix(F, "F")
    n = F.shape[0]
    F = as_matrix(F, "F", (n, n))
    H = as_matrix(H, "H", (None, n))
    Q = as_noise(Q, "Q", n)
    R = as_noise(R, "R", H.shape[0])
    if kind not in ("predicted", "filtered"):
        raise InputError(f"kind must be 'predicted' or 'filtered'; got {kind!r}")
    if np.linalg.eigvalsh(R)[0] <= 0.0:
        raise InputError("R must be positive definite for the steady state")
    q_eig, q_vec = np.linalg.eigh(Q)
    if q_eig[0] < -1e-12 * max(1.0, abs(q_eig[-1])):
        raise InputError("Q must be positive semi-definite")
    G = q_vec * np.sqrt(np.clip(q_eig, 0.0, None))
    bad = _unreached_modes(F.T, H.T)
    if bad:
        raise InputError(f"(F, H) is not detectable: modes {_fmt_modes(bad)} are not observable")
    bad = _unreached_modes(F, G)
    if bad:
        raise InputError(f"(F, Q) is not stabilizable: modes {_fmt_modes(bad)} get no process noise")
    try:
        P = solve_discrete_are(F.T, H.T, Q, R)
    except (LinAlgError, ValueError) as exc:
        raise InputError(f"the Riccati equation (12.40) has no stabilizing solution: {exc}") from None
    P = _sym(P)
    if kind == "filtered":
        PHt = P @ H.T
        P = _sym(P - PHt @ np.linalg.solve(H @ PHt + R, PHt.T))
    return P


class KalmanFilter:
    """A linear Kalman filter holding its model (F, H, Q, R, B) and the current ``mean`` and ``cov``.

    Built for loops over long recordings: shapes are checked once here, and ``predict`` / ``update`` run
    bare matrix arithmetic with precomputed transposes and a Cholesky solve of S (no inverse). The update uses
    the standard form (I - K H) P or, with ``form="joseph"``, the Joseph form; ``cov`` is re-symmetrized every
    few updates (its asymmetry stays at rounding level; ``belief`` returns it symmetrized). After ``update``,
    ``innovation``, ``S`` and ``K`` describe the last measurement, and ``nis`` / ``log_likelihood`` are
    computed on demand.
    """

    def __init__(self, F, H, Q, R, belief: Gaussian, B=None, form: str = "standard"):
        n = _belief_dim(belief)
        self._F = as_matrix(F, "F", (n, n))
        self._H = as_matrix(H, "H", (None, n))
        k = self._H.shape[0]
        self._Q = as_noise(Q, "Q", n)
        self._R = as_noise(R, "R", k)
        if np.linalg.eigvalsh(self._R)[0] <= 0.0:
            raise InputError("R must be positive definite")
        self._B = None if B is None else as_matrix(B, "B", (n, None))
        if form not in ("standard", "joseph"):
            raise InputError(f"form must be 'standard' or 'joseph' for KalmanFilter; got {form!r}")
        self._joseph = form == "joseph"
        self._Ft = np.ascontiguousarray(self._F.T)
        self._Ht = np.ascontiguousarray(self._H.T)
        self._I = np.eye(n)
        self._z_shape = (k,)
        self._u_shape = None if self._B is None else (self._B.shape[1],)
        self.mean = belief.mean.copy()
        self.cov = belief.cov.copy()
        self.innovation = None
        self.S = None
        self._Kt = None
        self._chol = None
        self._unsymmetrized = 0

    F = property(lambda self: self._F, doc="The state transition matrix (n, n), fixed at construction.")
    H = property(lambda self: self._H, doc="The measurement matrix (k, n).")
    Q = property(lambda self: self._Q, doc="The process noise covariance (n, n).")
    R = property(lambda self: self._R, doc="The measurement noise covariance (k, k).")
    B = property(lambda self: self._B, doc="The input matrix (n, m), or None.")

    @classmethod
    def from_model(cls, model, belief: Gaussian, form: str = "standard") -> KalmanFilter:
        """A filter for any model with attributes F, H, Q, R and B (e.g. ``LinearGaussianModel``)."""
        return cls(model.F, model.H, model.Q, model.R, belief, B=model.B, form=form)

    def predict(self, u=None) -> None:
        """Time update in place: x = F x + B u, P = F P F^T + Q."""
        F = self._F
        x = np.dot(F, self.mean)
        if u is not None:
            if self._u_shape is None:
                raise InputError("u was given but the filter has no B")
            if np.shape(u) != self._u_shape:
                raise InputError(f"u must have shape {self._u_shape}, got {np.shape(u)}")
            x += np.dot(self._B, u)
        self.mean = x
        self.cov = np.dot(np.dot(F, self.cov), self._Ft) + self._Q

    def update(self, z) -> None:
        """Measurement update in place with the measurement ``z`` ``(k,)``."""
        if getattr(z, "shape", None) != self._z_shape:
            z = np.asarray(z, dtype=float)
            if z.shape != self._z_shape:
                raise InputError(f"z must have shape {self._z_shape}, got {z.shape}")
        P = self.cov
        PHt = np.dot(P, self._Ht)
        S = np.dot(self._H, PHt) + self._R
        c, fail = dpotrf(S)
        if fail:
            raise InputError("innovation covariance S = H P H^T + R is not positive definite")
        Kt, _ = dpotrs(c, PHt.T)
        y = z - np.dot(self._H, self.mean)
        self.mean = self.mean + np.dot(y, Kt)
        if self._joseph:
            A = self._I - np.dot(Kt.T, self._H)
            P = np.dot(np.dot(A, P), A.T) + np.dot(np.dot(Kt.T, self._R), Kt)
        else:
            P = P - np.dot(PHt, Kt)
        self._unsymmetrized += 1
        if self._unsymmetrized == _RESYMMETRIZE_EVERY:
            self._unsymmetrized = 0
            P = np.add(P, P.T) * 0.5
        self.cov = P
        self.innovation = y
        self.S = S
        self._Kt = Kt
        self._chol = c

    @property
    def K(self) -> np.ndarray:
        """The gain of the last update, ``(n, k)`` (None before the first update)."""
        return None if self._Kt is None else self._Kt.T

    @property
    def nis(self) -> float:
        """NIS nu^T S^-1 nu of the last update."""
        if self.innovation is None:
            raise InputError("no update has run yet")
        w, _ = dpotrs(self._chol, self.innovation)
        return float(self.innovation @ w)

    @property
    def log_likelihood(self) -> float:
        """log N(nu; 0, S) of the last update."""
        logdet = 2.0 * float(np.sum(np.log(np.diag(self._chol))))
        return -0.5 * (self.nis + logdet + len(self.innovation) * _LOG_2PI)

    @property
    def belief(self) -> Gaussian:
        """The current belief as a Gaussian (a copy, covariance symmetrized)."""
        return Gaussian._trusted(self.mean.copy(), _sym(self.cov))


def predict_arrays(x, P, F, Q, Bu):
    """Prediction on trusted arrays; ``Bu`` is the control term B u or None."""
    x = F @ x
    if Bu is not None:
        x = x + Bu
    return x, _sym(F @ P @ F.T + Q)


def update_arrays(x, P, z, H, R, form, gate):
    """Update on trusted arrays: ``(x+, P+, UpdateInfo)``; returns the prior arrays when the gate rejects."""
    k = z.shape[0]
    PHt = P @ H.T
    S = H @ PHt + R
    try:
        L = np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        raise InputError("innovation covariance S = H P H^T + R is not positive definite; check R") from None
    nu = z - H @ x
    w = solve_triangular(L, nu, lower=True)
    nis = float(w @ w)
    log_likelihood = -0.5 * (nis + 2.0 * float(np.sum(np.log(np.diag(L)))) + k * _LOG_2PI)
    accepted = True if gate is None else bool(_inside_gate(nis, k, gate))
    if form == "alternative" and accepted:
        P_new, K = _alternative_covariance_and_gain(P, H, R)
    else:
        K = cho_solve((L, True), PHt.T).T
        if not accepted:
            return x, P, UpdateInfo(nu, S, K, nis, log_likelihood, False)
        if form == "joseph":
            A = np.eye(x.shape[0]) - K @ H
            P_new = A @ P @ A.T + K @ R @ K.T
        else:
            P_new = P - K @ PHt.T
    return x + K @ nu, _sym(P_new), UpdateInfo(nu, S, K, nis, log_likelihood, True)


def _alternative_covariance_and_gain(P, H, R):
    """P+ = (P^-1 + H^T R^-1 H)^-1 and the alternative gain (12.10) K = P+ H^T R^-1."""
    try:
        P_c = cho_factor(P)
    except LinAlgError:
        raise InputError("form='alternative' needs a positive definite prior covariance") from None
    R_c = cho_factor(R)
    n = P.shape[0]
    information = cho_solve(P_c, np.eye(n)) + H.T @ cho_solve(R_c, H)
    P_new = _sym(cho_solve(cho_factor(information), np.eye(n)))
    K = cho_solve(R_c, H @ P_new).T
    return P_new, K


def _belief_dim(belief) -> int:
    if not isinstance(belief, Gaussian):
        raise InputError(f"belief must be a locmap Gaussian, got {type(belief).__name__}")
    return belief.dim


def _control(B, u, n):
    """B u ``(n,)`` from validated B ``(n, m)`` and u ``(m,)``, or None without u."""
    if u is None:
        return None
    if B is None:
        raise InputError("u was given without B")
    B = as_matrix(B, "B", (n, None))
    return B @ as_vector(u, "u", B.shape[1])


def _control_sequence(B, u, n, steps):
    """Per-step control terms ``(steps, n)`` from u ``(m,)`` or ``(steps, m)``, or None without u."""
    if u is None:
        return None
    if B is None:
        raise InputError("u was given without B")
    B = as_matrix(B, "B", (n, None))
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        return np.broadcast_to(B @ as_vector(u, "u", B.shape[1]), (steps, n))
    return as_matrix(u, "u", (steps, B.shape[1])) @ B.T


def _count(value, name: str) -> int:
    try:
        count = operator.index(value)
    except TypeError:
        raise InputError(f"{name} must be an integer, got {value!r}") from None
    if count < 1:
        raise InputError(f"{name} must be at least 1, got {count}")
    return count


def _unreached_modes(A, B, tol: float = 1e-7) -> list[complex]:
    """Eigenvalues of A with |lambda| >= 1 failing the PBH test rank [lambda I - A, B] = n."""
    n = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(np.hstack([A, B]), 2)))
    bad = []
    for lam in np.linalg.eigvals(A):
        if abs(lam) < 1.0 - 1e-10:
            continue
        sv = np.linalg.svd(np.hstack([lam * np.eye(n) - A, B]), compute_uv=False)
        if sv[-1] <= tol * scale:
            bad.append(complex(lam))
    return bad


def _fmt_modes(modes) -> str:
    return ", ".join(f"{m.real:.6g}" if abs(m.imag) < 1e-12 else f"{m:.6g}" for m in modes)


def _sym(P: np.ndarray) -> np.ndarray:
    return 0.5 * (P + P.T)
