"""The extended Kalman filter for user models: predict and update, linearized by (12.34)-(12.35).

A motion model brings its noise in input space: x' = f(x, u + w), w ~ N(0, U), so the predicted covariance is
P' = F P F^T + G U G^T + Q with F = df/dx and G = df/du at (x, u); ``Q`` adds noise directly in state space.
The update is the Kalman update (12.26)-(12.30) with H = dh/dx, the covariance in Joseph form
P+ = (I - K H) P (I - K H)^T + K R K^T. Models follow ``locmap.estimation.interfaces``; a model without
analytic Jacobians is linearized by central differences. Per-step work does only cheap shape checks.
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

_LOG_2PI = math.log(2.0 * math.pi)


def predict(belief: Gaussian, model, u=None, u_cov=None, Q=None) -> Gaussian:
    """Propagate ``belief`` through x' = f(x, u): mean f(x, u), covariance F P F^T + G U G^T + Q.

    ``u_cov`` is the covariance U of the input ``u`` (input-space noise, needs ``u``), ``Q`` process noise
    added in state space; either may be omitted. F and G come from ``model.jacobians(x, u)``, or from central
    differences when the model has no ``jacobians``. The mean is f's own (f returns wrapped angles).
    """
    x, P = belief.mean, belief.cov
    n = x.shape[0]
    if u is not None:
        u = np.asarray(u, dtype=float)
    elif u_cov is not None:
        raise InputError("u_cov needs the input u")
    x_new = np.asarray(model.f(x, u), dtype=float)
    if x_new.shape != (n,):
        raise InputError(f"model.f returned shape {x_new.shape}, expected ({n},)")
    F, G = _motion_jacobians(model, x, u, u_cov is not None)
    if F.shape != (n, n):
        raise InputError(f"the motion Jacobian F has shape {F.shape}, expected ({n}, {n})")
    P_new = F.dot(P).dot(F.T)
    if u_cov is not None:
        U = np.asarray(u_cov, dtype=float)
        m = u.shape[0]
        if U.shape != (m, m):
            raise InputError(f"u_cov must have shape ({m}, {m}), got {U.shape}")
        if G.shape != (n, m):
            raise InputError(f"the input Jacobian G has shape {G.shape}, expected ({n}, {m})")
        P_new += G.dot(U).dot(G.T)
    if Q is not None:
        Q = np.asarray(Q, dtype=float)
        if Q.shape != (n, n):
            raise InputError(f"Q must have shape ({n}, {n}), got {Q.shape}")
        P_new += Q
    return Gaussian._trusted(x_new, P_new)


def update(belief: Gaussian, z, model, R, gate: float | None = None) -> tuple[Gaussian, UpdateInfo]:
    """Correct ``belief`` with the measurement ``z ~ N(h(x), R)``, (12.26)-(12.30).

    Innovation nu = z - h(x) by the model's ``residual`` (angles wrapped), S = H P H^T + R, K = P H^T S^-1,
    mean x + K nu wrapped by the model's ``normalize``, covariance in Joseph form. With ``gate`` (a chi-square
    probability, e.g. 0.99) a measurement whose NIS exceeds the gate is rejected: the prior comes back
    unchanged and ``info.accepted`` is False.
    """
    x = belief.mean
    z = np.asarray(z, dtype=float)
    zhat = np.asarray(model.h(x), dtype=float)
    if z.ndim != 1 or z.shape != zhat.shape:
        raise InputError(f"z must have shape {zhat.shape} (the shape of h(x)), got {z.shape}")
    H = _measurement_jacobian(model, x)
    return _correct(belief, residual(model, z, zhat), H, R, model, gate)


def update_batch(
    belief: Gaussian, zs, models, R_list, gate: float | None = None
) -> tuple[Gaussian, UpdateInfo]:
    """One update with several measurements stacked (centralized fusion): z = [z_1; ...], R = diag(R_1, ...).

    The measurement noises are independent of each other. ``gate`` tests the stacked innovation as a whole
    (chi-square with the total measurement dimension). The state is wrapped by the first model's
    ``normalize``.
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
        zhat = np.asarray(model.h(x), dtype=float)
        if z.ndim != 1 or z.shape != zhat.shape:
            raise InputError(f"zs[{i}] must have shape {zhat.shape} (the shape of h(x)), got {z.shape}")
        nus.append(residual(model, z, zhat))
        Hs.append(_measurement_jacobian(model, x))
    sizes = [nu.shape[0] for nu in nus]
    R = np.zeros((sum(sizes), sum(sizes)))
    start = 0
    for i, (k, Ri) in enumerate(zip(sizes, R_list, strict=True)):
        Ri = np.asarray(Ri, dtype=float)
        if Ri.shape != (k, k):
            raise InputError(f"R_list[{i}] must have shape ({k}, {k}), got {Ri.shape}")
        R[start : start + k, start : start + k] = Ri
        start += k
    return _correct(belief, np.concatenate(nus), np.vstack(Hs), R, models[0], gate)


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


def _rows(fun, x):
    """fun on one state, or row by row on a batch ``(N, n)``."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 2:
        return np.stack([np.asarray(fun(row), dtype=float) for row in x])
    return fun(x)


def _evaluate(fun_or_array, x, u):
    return fun_or_array(x, u) if callable(fun_or_array) else fun_or_array


def _motion_jacobians(model, x, u, need_G: bool):
    own = getattr(model, "jacobians", None)
    if own is not None:
        F, G = own(x, u)
        return np.asarray(F, dtype=float), np.asarray(G, dtype=float)
    state_diff = lambda a, b: normalize(model, a - b)
    F = numerical_jacobian(lambda xx: model.f(xx, u), x, diff=state_diff)
    G = numerical_jacobian(lambda uu: model.f(x, uu), u, diff=state_diff) if need_G else None
    return F, G


def _measurement_jacobian(model, x):
    own = getattr(model, "jacobian", None)
    if own is not None:
        return np.asarray(own(x), dtype=float)
    return numerical_jacobian(model.h, x, diff=lambda a, b: residual(model, a, b))


def _correct(belief: Gaussian, nu, H, R, model, gate):
    """The Kalman correction for an innovation ``nu`` with Jacobian ``H`` and noise ``R``, Joseph form.

    ``ndarray.dot`` rather than ``@``: for these small matrices it has a third of the matmul overhead.
    """
    x, P = belief.mean, belief.cov
    n, k = x.shape[0], nu.shape[0]
    if H.shape != (k, n):
        raise InputError(f"the measurement Jacobian H has shape {H.shape}, expected ({k}, {n})")
    R = np.asarray(R, dtype=float)
    if R.shape != (k, k):
        raise InputError(f"R must have shape ({k}, {k}), got {R.shape}")
    PHt = P.dot(H.T)
    S = H.dot(PHt) + R
    S_inv, logdet = _inverse_logdet(S)
    K = PHt.dot(S_inv)
    y = S_inv.dot(nu)
    nis = float(nu.dot(y))
    if not math.isfinite(nis):
        raise InputError("the innovation is not finite (NaN or infinite values in z or the model's h)")
    log_likelihood = -0.5 * (nis + logdet + k * _LOG_2PI)
    if gate is not None and nis > chi2_threshold(gate, k):
        return belief, UpdateInfo(nu, S, K, nis, log_likelihood, False)
    A = _eye(n) - K.dot(H)
    P_new = A.dot(P).dot(A.T) + K.dot(R).dot(K.T)
    x_new = normalize(model, x + PHt.dot(y))
    return Gaussian._trusted(x_new, P_new), UpdateInfo(nu, S, K, nis, log_likelihood, True)


def _inverse_logdet(S):
    """S^-1 and log det S of an innovation covariance; closed forms for 1x1 and 2x2 (the common sensors)."""
    k = S.shape[0]
    if k == 1:
        det = S[0, 0]
        inv = 1.0 / S if det > 0.0 else None
    elif k == 2:
        (a, b), (c, d) = S.tolist()
        det = a * d - b * c
        inv = np.array([[d / det, -b / det], [-c / det, a / det]]) if det > 0.0 and a > 0.0 else None
    else:
        try:
            L = np.linalg.cholesky(S)
        except np.linalg.LinAlgError:
            inv = None
        else:
            Linv = np.linalg.inv(L)
            return Linv.T @ Linv, 2.0 * float(np.sum(np.log(np.diag(L))))
    if inv is None:
        raise InputError("the innovation covariance S = H P H^T + R is not positive definite (check R and P)")
    return inv, math.log(det)


@lru_cache(maxsize=32)
def _eye(n: int) -> np.ndarray:
    eye = np.eye(n)
    eye.flags.writeable = False
    return eye
