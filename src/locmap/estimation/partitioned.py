"""The EKF for big states: predict and update in place, touching only the states a step or reading depends on.

A step or a reading of a big state (EKF-SLAM's map, a calibrated filter's per-landmark errors, several
robots) depends on a few of its n states, ``idx`` (k of them). Its model is written on the sub-state x[idx]
alone: a motion model's f and (F, G) on it, a measurement model's h and H = dh/dx[idx]
(``locmap.estimation.interfaces``, with the optional fused ``f_and_jacobians`` / ``h_and_jacobian``,
``residual``). The full-size Jacobians are zero outside idx (identity rows for a step), so (12.39) and
(12.26)-(12.30) need only

    predict:  x[idx] = f(x[idx], u);  P[idx, :] = F P[idx, :];  P[:, idx] = P[idx, :]^T;
              P[idx, idx] = F P[idx, idx] F^T + G U G^T + Q                            O(n k^2)
    update:   P H^T = P[:, idx] H^T,  S = H P[idx, idx] H^T + R,  K = P H^T S^-1,
              x += K nu,  P -= K S K^T = W W^T with W = P H^T L^-T, S = L L^T          O(n k m + n^2 m)

for a reading of dimension m: no n x n product, no n x n inverse; the rank-m downdate W W^T is the only
O(n^2) term, and it is symmetric by construction. ``predict_diagonal`` moves states whose F is diagonal
(first-order Gauss-Markov errors, x_i' = d_i x_i) in O(n k). The arrays ``x`` (n,) and ``P`` (n, n) are
changed in place (views of larger buffers work); ``idx`` is a slice or an index array. The update returns
the generic EKF's diagnostics (``UpdateInfo``: innovation, S, gain K (n, m), NIS, log-likelihood, gate
decision) and equals ``locmap.estimation.ekf.update`` with the zero-padded H to rounding.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .ekf import linearize_measurement, linearize_motion
from .gating import chi2_threshold
from .gaussian import UpdateInfo
from .interfaces import residual

__all__ = ["predict", "predict_diagonal", "update"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


_LOG_2PI = math.log(2.0 * math.pi)
_ndarray = np.ndarray


def predict(x, P, idx, model, u=None, u_cov=None, Q=None) -> np.ndarray:
    """Move the states ``idx`` through ``model`` (a MotionModel of x[idx]) with input ``u``; returns F (k, k).

    x[idx] = f(x[idx], u) (f wraps its own angles); P[idx, :] = F P[idx, :] and its transpose, the block
    F P[idx, idx] F^T + G U G^T + Q (symmetrized), U = ``u_cov`` the input covariance and ``Q`` (k, k) noise
    in the sub-state's space; the other states and their covariances are untouched.
    """
    xs = x[idx]
    u, new, F, G = linearize_motion(model, xs, u, u_cov)
    k = xs.shape[0]
    if new.__class__ is not _ndarray:
        new = np.asarray(new, dtype=float)
    if F.__class__ is not _ndarray:
        F = np.asarray(F, dtype=float)
    if new.shape != (k,) or F.shape != (k, k):
        raise InputError(f"the model returned f {new.shape} and F {F.shape}, expected ({k},) and ({k}, {k})")
    rows = F.dot(P[idx])
    block = rows[:, idx].dot(F.T)
    if u_cov is not None:
        G, U = np.asarray(G, dtype=float), np.asarray(u_cov, dtype=float)
        m = u.shape[0]
        if U.shape != (m, m) or G.shape != (k, m):
            raise InputError(f"u_cov must be ({m}, {m}) and G ({k}, {m}), got {U.shape} and {G.shape}")
        block += G.dot(U).dot(G.T)
    if Q is not None:
        if Q.__class__ is not _ndarray:
            Q = np.asarray(Q, dtype=float)
        if Q.shape != (k, k):
            raise InputError(f"Q must have shape ({k}, {k}), got {Q.shape}")
        block += Q
    block += block.T
    block *= 0.5
    P[idx] = rows
    P[:, idx] = rows.T
    if idx.__class__ is slice:
        P[idx, idx] = block
    else:
        P[np.ix_(idx, idx)] = block
    x[idx] = new
    return F


def predict_diagonal(x, P, idx, d, q=None) -> None:
    """The linear step x_i' = d_i x_i + w_i of the states ``idx`` (F diagonal, e.g. Gauss-Markov decays):
    P[idx, :] and P[:, idx] scaled by ``d`` (k,), the variances raised by ``q`` (k,) [var(w_i)], O(n k)."""
    x[idx] *= d
    P[idx] *= d[:, None]
    P[:, idx] *= d
    if q is not None:
        np.einsum("ii->i", P)[idx] += q  # a writeable view of the diagonal


def update(
    x, P, idx, z, model, R, gate: float | None = None, normalize=None, iterations: int = 1
) -> UpdateInfo:
    """Correct with ``z ~ N(h(x[idx]), R)``, (12.26)-(12.30) with H nonzero on the states ``idx`` only.

    ``model`` is a MeasurementModel of the sub-state x[idx] (its H is (m, k)); the innovation is its
    ``residual`` (angles wrapped). ``normalize(x)`` (e.g. ``wrap_heading``) returns the whole corrected
    state with its angles wrapped (it may wrap in place: x is a fresh array). With ``gate`` (a chi-square
    probability) a reading whose NIS exceeds the gate's quantile is rejected and x, P stay as they were.
    ``iterations`` > 1 iterates the update (IEKF, Gauss-Newton on the prior and the reading: relinearize
    at x_i, nu_i = z - h(x_i) - H_i (x - x_i), stop once an iterate moves less than 1e-6); the gate and
    the returned diagnostics are those at the prior.
    """
    if iterations < 1:
        raise InputError(f"iterations must be at least 1, got {iterations!r}")
    wrap = (lambda v: v) if normalize is None else normalize
    z = np.asarray(z, dtype=float)
    Pc = P[:, idx]
    zhat, H = _predicted(model, x[idx])
    nu = residual(model, z, zhat)
    m = nu.shape[0]
    R = np.asarray(R, dtype=float)
    if z.shape != zhat.shape or z.ndim != 1 or H.shape != (m, Pc.shape[1]) or R.shape != (m, m):
        raise InputError(
            f"z {z.shape}, h {zhat.shape}, H {H.shape} and R {R.shape} do not fit a reading of {Pc.shape[1]} "
            f"states: expected z and h ({m},), H ({m}, {Pc.shape[1]}), R ({m}, {m})"
        )
    PHt = Pc.dot(H.T)
    S = H.dot(PHt[idx]) + R
    Linv, nis, logdet = _whitening(S, nu)
    S_inv = Linv.T.dot(Linv)
    K = PHt.dot(S_inv)
    log_likelihood = -0.5 * (nis + logdet + m * _LOG_2PI)
    if gate is not None and nis > chi2_threshold(gate, m):
        return UpdateInfo(nu, S, K, nis, log_likelihood, False)
    W, step = PHt.dot(Linv.T), K.dot(nu)
    xi = wrap(x + step)
    for _ in range(iterations - 1):
        zhat, H = _predicted(model, xi[idx])
        e = residual(model, z, zhat) + H.dot(wrap(xi - x)[idx])  # z - h(x_i) - H_i (x - x_i)
        PHt = Pc.dot(H.T)
        Linv = _whitening(H.dot(PHt[idx]) + R, e)[0]
        W = PHt.dot(Linv.T)
        new = x + W.dot(Linv.dot(e))
        done = float(np.max(np.abs(new - xi))) < 1e-6
        xi = wrap(new)
        if done:
            break
    x[:] = xi
    P -= W.dot(W.T)
    return UpdateInfo(nu, S, K, nis, log_likelihood, True)


def _predicted(model, xs) -> tuple[np.ndarray, np.ndarray]:
    """(h(xs), H) of ``model`` at the sub-state ``xs``, as float arrays."""
    zhat, H = linearize_measurement(model, xs)
    return np.asarray(zhat, dtype=float), np.asarray(H, dtype=float)


_NOT_PD = "the innovation covariance S = H P H^T + R is not positive definite (check R and P)"


def _whitening(S, nu) -> tuple[np.ndarray, float, float]:
    """(L^-1 (m, m) with S = L L^T, nu^T S^-1 nu, log det S): closed form for m <= 2, else by Cholesky.

    Raises InputError when S is not positive definite or the NIS is not finite.
    """
    m = S.shape[0]
    if m == 1:
        s = float(S[0, 0])
        if not s > 0.0:
            raise InputError(_NOT_PD)
        r = 1.0 / math.sqrt(s)
        e = float(nu[0]) * r
        Linv, nis, logdet = np.array(((r,),)), e * e, math.log(s)
    elif m == 2:
        (a, b), (_, d) = S.tolist()
        det = a * d - b * b
        if not (a > 0.0 and det > 0.0):
            raise InputError(_NOT_PD)
        l11 = math.sqrt(a)
        l21, l22 = b / l11, math.sqrt(det / a)
        Linv = np.array(((1.0 / l11, 0.0), (-l21 / (l11 * l22), 1.0 / l22)))
        n1, n2 = nu.tolist()
        w1, w2 = n1 / l11, (n2 - l21 * n1 / l11) / l22
        nis, logdet = w1 * w1 + w2 * w2, math.log(det)
    else:
        try:
            L = np.linalg.cholesky(S)
        except np.linalg.LinAlgError:
            raise InputError(_NOT_PD) from None
        Linv = np.linalg.inv(L)
        w = Linv.dot(nu)
        nis, logdet = float(w.dot(w)), 2.0 * float(np.sum(np.log(np.diag(L))))
    if not math.isfinite(nis):
        raise InputError("the innovation is not finite (NaN or infinite values in z or the model's h)")
    return Linv, nis, logdet
