"""The extended Kalman filter for user models: predict and update, linearized by (12.34)-(12.35).

A motion model brings its noise in input space: x' = f(x, u + w), w ~ N(0, U), so the predicted covariance is
P' = F P F^T + G U G^T + Q with F = df/dx and G = df/du at (x, u); ``Q`` adds noise directly in state space.
The update is the Kalman update (12.26)-(12.30) with H = dh/dx. Its covariance is by default the short form
P+ = P - K S K^T, evaluated as P - K (P H^T)^T (one product: K S = P H^T), with S^-1, the NIS and log det S
in closed form for the 1- and 2-dimensional measurements of the usual sensors (no ``np.linalg`` call);
``form="joseph"`` gives P+ = (I - K H) P (I - K H)^T + K R K^T instead. The two are equal for the optimal
gain K = P H^T S^-1 used here; Joseph's is a sum of positive semidefinite terms and first-order insensitive
to errors in K, so it is preferable when a measurement is far more precise than the prior (R << H P H^T,
where the short form subtracts nearly equal numbers and can lose positive definiteness) or when P is badly
conditioned. Neither form forces symmetry: both stay symmetric to rounding, as filterpy's.
Models follow ``locmap.estimation.interfaces``; a model without analytic Jacobians is linearized by central
differences, and one that computes a value and its Jacobians together may offer both in one call
(``f_and_jacobians``, ``h_and_jacobian``). Per-step work does only cheap shape checks; arguments and model
outputs that are already arrays are used as they are (no ``np.asarray`` call), others are converted to float
arrays.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..errors import InputError
from .gating import chi2_threshold
from .gaussian import Gaussian, UpdateInfo
from .interfaces import normalize, residual
from .jacobians import numerical_jacobian

__all__ = ["FunctionModel", "linearize_measurement", "linearize_motion", "predict", "update", "update_batch"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


_LOG_2PI = math.log(2.0 * math.pi)
_ndarray = np.ndarray


def predict(belief: Gaussian, model, u=None, u_cov=None, Q=None) -> Gaussian:
    """Propagate ``belief`` through x' = f(x, u): mean f(x, u), covariance F P F^T + G U G^T + Q.

    ``u_cov`` is the covariance U of the input ``u`` (input-space noise, needs ``u``), ``Q`` process noise
    added in state space; either may be omitted. F and G come from ``model.jacobians(x, u)``, or from central
    differences when the model has no ``jacobians``. The mean is f's own (f returns wrapped angles). For a
    one-dimensional input or state, ``u``, ``u_cov`` and ``Q`` may be numbers.
    """
    x, P = belief.mean, belief.cov
    u, x_new, F, G = linearize_motion(model, x, u, u_cov)
    x_new = np.asarray(x_new, float)
    if F.__class__ is not _ndarray:
        F = np.asarray(F, float)
    if x_new.shape != x.shape or F.shape != P.shape:
        n = x.shape[0]
        raise InputError(
            f"model.f returned shape {x_new.shape} and the motion Jacobian F {F.shape}, expected ({n},) and "
            f"({n}, {n})"
        )
    P_new = F.dot(P).dot(F.T)
    if u_cov is not None:
        U = u_cov if u_cov.__class__ is _ndarray else np.asarray(u_cov, float)
        if G.__class__ is not _ndarray:
            G = np.asarray(G, float)
        m = u.shape[0]
        U = U.reshape(1, 1) if U.ndim == 0 and m == 1 else U
        if U.shape != (m, m) or G.shape != (x.shape[0], m):
            raise InputError(
                f"u_cov must have shape ({m}, {m}) and the input Jacobian G ({x.shape[0]}, {m}), got "
                f"{U.shape} and {G.shape}"
            )
        P_new += G.dot(U).dot(G.T)
    if Q is not None:
        Q = np.asarray(Q, float)
        Q = Q.reshape(1, 1) if Q.ndim == 0 and P.shape == (1, 1) else Q
        if Q.shape != P.shape:
            raise InputError(f"Q must have shape {P.shape}, got {Q.shape}")
        P_new += Q
    return _gaussian(x_new, P_new)


def update(
    belief: Gaussian, z, model, R, gate: float | None = None, form: str = "short"
) -> tuple[Gaussian, UpdateInfo]:
    """Correct ``belief`` with the measurement ``z ~ N(h(x), R)``, (12.26)-(12.30).

    Innovation nu = z - h(x) by the model's ``residual`` (angles wrapped), S = H P H^T + R, K = P H^T S^-1,
    mean x + K nu wrapped by the model's ``normalize``, covariance P - K S K^T (``form="short"``) or in
    Joseph form (``form="joseph"``, see the module notes). With ``gate`` (a chi-square probability, e.g.
    0.99) a measurement whose NIS exceeds the gate is rejected: the prior comes back unchanged and
    ``info.accepted`` is False. A one-dimensional ``z`` and its ``R`` may be numbers.
    """
    x, P = belief.mean, belief.cov
    if z.__class__ is not _ndarray:
        z = np.asarray(z, float)
    zhat, H = linearize_measurement(model, x)
    if zhat.__class__ is not _ndarray:
        zhat = np.asarray(zhat, float)
    if z.shape != zhat.shape or z.ndim != 1:
        if not (z.ndim == 0 and zhat.shape == (1,)):  # a number for a one-dimensional measurement
            raise InputError(f"z must have shape {zhat.shape} (the shape of h(x)), got {z.shape}")
        z = z.reshape(1)
    if H.__class__ is not _ndarray:
        H = np.asarray(H, float)
    own = getattr(model, "residual", None)
    nu = own(z, zhat) if own is not None else z - zhat
    # few numpy calls (each about half a microsecond), 2x2 arithmetic on floats; ndarray.dot rather than @:
    # for these small matrices it has a third of the matmul overhead
    k = nu.shape[0]
    if R.__class__ is not _ndarray:
        R = np.asarray(R, float)
    if R.ndim == 0 and k == 1:  # a variance for a one-dimensional measurement
        R = R.reshape(1, 1)
    if H.shape != (k, x.shape[0]) or R.shape != (k, k):
        raise InputError(
            f"R must have shape ({k}, {k}) and the measurement Jacobian H ({k}, {x.shape[0]}), got {R.shape} "
            f"and {H.shape}"
        )
    if form != "short" and form != "joseph":
        raise InputError(f"form must be 'short' or 'joseph', got {form!r}")
    PHt = P.dot(H.T)
    S = H.dot(PHt)
    S += R
    if k == 2:  # the usual range-bearing (or 2-D position) measurement: S^-1 = adj(S) / det S
        (a, b), (_, d) = S.tolist()
        det = a * d - b * b
        if not (a > 0.0 and det > 0.0):
            raise InputError(_NOT_PD)
        n1, n2 = nu.tolist()
        s11, s12, s22 = d / det, -b / det, a / det
        nis = s11 * n1 * n1 + 2.0 * s12 * n1 * n2 + s22 * n2 * n2
        logdet = math.log(det)
        S_inv = np.array(((s11, s12), (s12, s22)))
    else:
        S_inv, nis, logdet = _inverse_nis_logdet(S, nu)
    if not math.isfinite(nis):
        raise InputError("the innovation is not finite (NaN or infinite values in z or the model's h)")
    K = PHt.dot(S_inv)
    log_likelihood = -0.5 * (nis + logdet + k * _LOG_2PI)
    if gate is not None and nis > chi2_threshold(gate, k):
        return belief, _info(nu, S, K, nis, log_likelihood, False)
    if form == "joseph":
        A = _eye(x.shape[0]) - K.dot(H)
        P_new = A.dot(P).dot(A.T) + K.dot(R).dot(K.T)
    else:
        P_new = P - K.dot(PHt.T)
    x_new = K.dot(nu)
    x_new += x
    own = getattr(model, "normalize", None)
    return _gaussian(x_new if own is None else own(x_new), P_new), _info(nu, S, K, nis, log_likelihood, True)


def update_batch(
    belief: Gaussian, zs, models, R_list, gate: float | None = None, form: str = "short"
) -> tuple[Gaussian, UpdateInfo]:
    """One update with several measurements stacked (centralized fusion): z = [z_1; ...], R = diag(R_1, ...).

    The measurement noises are independent of each other. ``gate`` tests the stacked innovation as a whole
    (chi-square with the total measurement dimension). The state is wrapped by the first model's
    ``normalize``; ``form`` as in ``update``.
    """
    zs, models, R_list = list(zs), list(models), list(R_list)
    if not (len(zs) == len(models) == len(R_list)) or not zs:
        raise InputError(
            f"zs, models and R_list must be non-empty and of one length, got {len(zs)}, {len(models)}, "
            f"{len(R_list)}"
        )
    x = belief.mean
    nus, Hs = [], []
    for i, (z, model) in enumerate(zip(zs, models, strict=True)):
        z = np.asarray(z, dtype=float)
        zhat, H = linearize_measurement(model, x)
        zhat = np.asarray(zhat, dtype=float)
        if z.ndim != 1 or z.shape != zhat.shape:
            raise InputError(f"zs[{i}] must have shape {zhat.shape} (the shape of h(x)), got {z.shape}")
        nus.append(residual(model, z, zhat))
        Hs.append(np.asarray(H, dtype=float))
    sizes = [nu.shape[0] for nu in nus]
    R = np.zeros((sum(sizes), sum(sizes)))
    start = 0
    for i, (k, Ri) in enumerate(zip(sizes, R_list, strict=True)):
        Ri = np.asarray(Ri, dtype=float)
        if Ri.shape != (k, k):
            raise InputError(f"R_list[{i}] must have shape ({k}, {k}), got {Ri.shape}")
        R[start : start + k, start : start + k] = Ri
        start += k
    nu = np.concatenate(nus)
    return update(belief, nu, _Linearized(nu, np.vstack(Hs), models[0]), R, gate, form)


class FunctionModel:
    """Plain functions as a motion and/or measurement model.

    ``f(x, u) -> (n,)`` and ``h(x) -> (k,)`` take one state ``(n,)``. ``F(x, u)``, ``G(x, u)`` and ``H(x)``
    are their Jacobians (df/dx, df/du, dh/dx), each a function or a constant array (a linear model); a missing
    one is computed by central differences. ``residual(z, zhat)`` wraps measurement angles, ``normalize(x)``
    state angles. Each function takes one state (or measurement); called with a batch ``(N, n)`` (as the UKF
    does) the adapter evaluates it row by row.
    """

    def __init__(self, f=None, h=None, F=None, H=None, G=None, residual=None, normalize=None):
        self._f, self._h, self._F, self._H, self._G = f, h, F, H, G
        self._residual, self._normalize = residual, normalize

    def f(self, x, u):
        if self._f is None:
            raise InputError("this FunctionModel has no motion function f")
        return _rows(lambda row: self._f(row, u), x)

    def h(self, x):
        if self._h is None:
            raise InputError("this FunctionModel has no measurement function h")
        return _rows(self._h, x)

    def jacobians(self, x, u):
        """(F, G) at (x, u); G is ``(n, 0)`` without an input."""
        F = (
            _evaluate(self._F, x, u)
            if self._F is not None
            else numerical_jacobian(lambda xx: self.f(xx, u), x, diff=self._state_diff)
        )
        if self._G is not None:
            G = _evaluate(self._G, x, u)
        elif u is None:
            G = np.zeros((np.shape(x)[0], 0))
        else:
            G = numerical_jacobian(lambda uu: self.f(x, uu), u, diff=self._state_diff)
        return np.asarray(F, dtype=float), np.asarray(G, dtype=float)

    def jacobian(self, x):
        """H = dh/dx at x."""
        if self._H is None:
            return numerical_jacobian(self.h, x, diff=self.residual)
        return np.asarray(self._H(x) if callable(self._H) else self._H, dtype=float)

    def residual(self, z, zhat):
        if self._residual is None:
            return z - zhat
        z, zhat = np.asarray(z, dtype=float), np.asarray(zhat, dtype=float)
        if z.ndim == 2 or zhat.ndim == 2:
            z, zhat = np.broadcast_arrays(z, zhat)
            return np.stack(
                [np.asarray(self._residual(a, b), dtype=float) for a, b in zip(z, zhat, strict=True)]
            )
        return self._residual(z, zhat)

    def normalize(self, x):
        return x if self._normalize is None else _rows(self._normalize, x)

    def _state_diff(self, a, b):
        return self.normalize(a - b)


class _Linearized:
    """update_batch's models, already evaluated at the prior mean: given z = the stacked innovation,
    ``h`` is zero, so the innovation passes through unchanged; ``jacobian`` the stacked Jacobians, and the
    state is wrapped by the first model's ``normalize``."""

    def __init__(self, nu, H, first):
        self._zero, self._H = np.zeros_like(nu), H
        own = getattr(first, "normalize", None)
        if own is not None:
            self.normalize = own

    def h(self, x):
        return self._zero

    def jacobian(self, x):
        return self._H


def _rows(fun, x):
    """fun on one state, or row by row on a batch ``(N, n)``."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 2:
        return np.stack([np.asarray(fun(row), dtype=float) for row in x])
    return fun(x)


def _evaluate(fun_or_array, x, u):
    return fun_or_array(x, u) if callable(fun_or_array) else fun_or_array


def linearize_motion(model, x, u=None, u_cov=None) -> tuple:
    """``(u, f(x, u), F, G)`` of a motion model at (x, u), u as a float array: from ``f_and_jacobians``, else
    ``f`` and ``jacobians``, else central differences (G only when ``u_cov`` is given)."""
    if u is not None:
        u = np.asarray(u, float)
        if u.ndim == 0:  # a one-dimensional input given as a number
            u = u.reshape(1)
    elif u_cov is not None:
        raise InputError("u_cov needs the input u")
    fused = getattr(model, "f_and_jacobians", None)
    if fused is not None:
        return (u, *fused(x, u))
    own = getattr(model, "jacobians", None)
    if own is not None:
        return (u, model.f(x, u), *own(x, u))
    state_diff = lambda a, b: normalize(model, a - b)
    F = numerical_jacobian(lambda xx: model.f(xx, u), x, diff=state_diff)
    G = numerical_jacobian(lambda uu: model.f(x, uu), u, diff=state_diff) if u_cov is not None else None
    return u, model.f(x, u), F, G


def linearize_measurement(model, x) -> tuple:
    """``(h(x), H)`` of a measurement model at x: from ``h_and_jacobian``, else ``h`` and ``jacobian``,
    else central differences of h (differences through the model's ``residual``)."""
    fused = getattr(model, "h_and_jacobian", None)
    if fused is not None:
        return fused(x)
    own = getattr(model, "jacobian", None)
    if own is not None:
        return model.h(x), own(x)
    return model.h(x), numerical_jacobian(model.h, x, diff=lambda a, b: residual(model, a, b))


_NOT_PD = "the innovation covariance S = H P H^T + R is not positive definite (check R and P)"


def _inverse_nis_logdet(S, nu):
    """(S^-1, nu^T S^-1 nu, log det S) of a k != 2 measurement: closed form for k = 1, else by Cholesky.

    Raises InputError when S is not positive definite.
    """
    if S.shape[0] == 1:
        s = float(S[0, 0])
        if not s > 0.0:
            raise InputError(_NOT_PD)
        e = float(nu[0])
        return np.array(((1.0 / s,),)), e * e / s, math.log(s)
    try:
        L = np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        raise InputError(_NOT_PD) from None
    Linv = np.linalg.inv(L)
    w = Linv.dot(nu)
    return Linv.T.dot(Linv), float(w.dot(w)), 2.0 * float(np.sum(np.log(np.diag(L))))


_NEW = object.__new__


def _gaussian(mean: np.ndarray, cov: np.ndarray) -> Gaussian:
    """``Gaussian._trusted``, inlined: the hot path's belief, fields set without validation."""
    g = _NEW(Gaussian)
    g.__dict__.update(mean=mean, cov=cov)
    return g


def _info(nu, S, K, nis, log_likelihood, accepted) -> UpdateInfo:
    """``UpdateInfo._trusted``, inlined."""
    info = _NEW(UpdateInfo)
    info.__dict__.update(innovation=nu, S=S, K=K, nis=nis, log_likelihood=log_likelihood, accepted=accepted)
    return info


@lru_cache(maxsize=32)
def _eye(n: int) -> np.ndarray:
    eye = np.eye(n)
    eye.flags.writeable = False
    return eye
