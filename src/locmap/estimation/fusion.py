"""Sensor fusion: centralized (one update with every measurement stacked), decentralized by (12.31a)-(12.31b)
(local estimates with a common prior, the prior's information subtracted), and covariance intersection for
estimates whose cross-correlation is unknown.

In the information form Y = P^-1 the chapter's fusion processor for N local estimates (x_i, P_i) that were
all updated from the same prior (xbar, Pbar) reads

    (12.31b)  P^-1   = sum_i P_i^-1 - (N - 1) Pbar^-1
    (12.31a)  P^-1 x = sum_i P_i^-1 x_i - (N - 1) Pbar^-1 xbar

which is the centralized update exactly when the measurement noises of the local processors are independent
and the models linear (or linearized at the same point): each local posterior's information is the prior's
plus its own measurements', and the prior would otherwise be counted N times.

States are ``(n,)``, covariances ``(n, n)``. Components listed in ``angle_dims`` are angles [rad]: they are
combined as wrapped deviations from a reference estimate and the result is wrapped to [-pi, pi).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError, cho_factor, cho_solve
from scipy.optimize import minimize, minimize_scalar

from .._checks import as_covariance, as_matrix, as_vector
from ..errors import InputError
from ..geometry.angles import wrap
from . import kalman
from .gaussian import Gaussian, UpdateInfo

__all__ = [
    "CRITERIA",
    "IntersectionResult",
    "centralized",
    "covariance_intersection",
    "decentralized",
    "independent",
]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


CRITERIA = ("trace", "det")


def centralized(prior: Gaussian, zs, Hs, Rs, form: str = "joseph") -> tuple[Gaussian, UpdateInfo]:
    """One Kalman update with all measurements stacked: z = [z_1; ...], H = [H_1; ...], R = diag(R_1, ...).

    The linear counterpart of ``locmap.estimation.ekf.update_batch``; the measurement noises are independent
    of each other. Returns ``(posterior, UpdateInfo)`` of the stacked update (``kalman.update``).
    """
    n = _gaussian(prior, "prior")
    zs, Hs, Rs = list(zs), list(Hs), list(Rs)
    if not zs or not (len(zs) == len(Hs) == len(Rs)):
        raise InputError(
            f"zs, Hs and Rs must be non-empty and of one length, got {len(zs)}, {len(Hs)}, {len(Rs)}"
        )
    Hs = [as_matrix(H, f"Hs[{i}]", (None, n)) for i, H in enumerate(Hs)]
    zs = [as_vector(z, f"zs[{i}]", H.shape[0]) for i, (z, H) in enumerate(zip(zs, Hs, strict=True))]
    Rs = [as_covariance(R, f"Rs[{i}]", H.shape[0]) for i, (R, H) in enumerate(zip(Rs, Hs, strict=True))]
    k = sum(H.shape[0] for H in Hs)
    R = np.zeros((k, k))
    start = 0
    for Ri in Rs:
        stop = start + Ri.shape[0]
        R[start:stop, start:stop] = Ri
        start = stop
    return kalman.update(prior, np.concatenate(zs), np.vstack(Hs), R, form=form)


def decentralized(prior: Gaussian, local: Sequence[Gaussian], angle_dims=()) -> Gaussian:
    """Fuse local posteriors ``local`` that share the common prior ``prior``, (12.31a)-(12.31b).

    P^-1 = sum_i P_i^-1 - (N - 1) Pbar^-1 and x = xbar + P sum_i P_i^-1 (x_i - xbar) (the same as (12.31a),
    written as deviations from the prior so angles can be wrapped). Raises InputError when the fused
    information is not positive definite (the local estimates did not come from this prior).
    """
    n = _gaussian(prior, "prior")
    local = _estimates(local, n, "local", minimum=1)
    dims = _angle_dims(angle_dims, n)
    Y_bar = _information(prior.cov, "prior.cov")
    Y = -(len(local) - 1) * Y_bar
    y = np.zeros(n)
    for i, est in enumerate(local):
        Yi = _information(est.cov, f"local[{i}].cov")
        Y += Yi
        y += Yi @ _deviation(est.mean, prior.mean, dims)
    return _from_information(Y, y, prior.mean, dims, "the fused information (12.31b)")


def independent(estimates: Sequence[Gaussian], angle_dims=()) -> Gaussian:
    """The fusion of estimates with independent errors: P^-1 = sum_i P_i^-1, P^-1 x = sum_i P_i^-1 x_i.

    Overconfident when the errors are correlated (a common prior, common process noise): then use
    ``decentralized`` (known common prior) or ``covariance_intersection`` (unknown correlation).
    """
    return _weighted(estimates, None, angle_dims)


@dataclass(frozen=True)
class IntersectionResult:
    """Covariance intersection: the fused ``belief`` and the weights ``omega (N,)`` (non-negative, sum 1)."""

    belief: Gaussian
    omega: np.ndarray


def covariance_intersection(
    estimates: Sequence[Gaussian], criterion: str = "trace", omega=None, angle_dims=()
) -> IntersectionResult:
    """Covariance intersection (Julier and Uhlmann): P^-1 = sum_i w_i P_i^-1, P^-1 x = sum_i w_i P_i^-1 x_i.

    Consistent for any cross-correlation of the estimates' errors. The weights w on the simplex minimize the
    fused covariance's trace or determinant (``criterion``), by a bounded scalar search for two estimates and
    SLSQP for more; ``omega (N,)`` fixes them instead.
    """
    if criterion not in CRITERIA:
        raise InputError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    estimates = _estimates(estimates, None, "estimates", minimum=1)
    infos = np.stack([_information(e.cov, f"estimates[{i}].cov") for i, e in enumerate(estimates)])
    if omega is None:
        w = _optimal_weights(infos, criterion)
    else:
        w = as_vector(omega, "omega", len(estimates))
        if np.any(w < 0.0) or not np.isclose(np.sum(w), 1.0):
            raise InputError(f"omega must be non-negative and sum to 1, got {w}")
    return IntersectionResult(_weighted(estimates, w, angle_dims, infos), w)


def _optimal_weights(infos: np.ndarray, criterion: str) -> np.ndarray:
    """Weights on the simplex minimizing trace or log det of (sum_i w_i Y_i)^-1."""
    N = infos.shape[0]
    if N == 1:
        return np.ones(1)

    def cost(w):
        Y = np.tensordot(w, infos, axes=1)
        sign, logdet = np.linalg.slogdet(Y)
        if sign <= 0:
            return np.inf
        return -logdet if criterion == "det" else float(np.trace(np.linalg.inv(Y)))

    if N == 2:
        res = minimize_scalar(
            lambda a: cost(np.array([a, 1.0 - a])),
            bounds=(0.0, 1.0),
            method="bounded",
            options={"xatol": 1e-10},
        )
        ends = [(cost(np.array([a, 1.0 - a])), a) for a in (0.0, 1.0, float(res.x))]
        a = min(e for e in ends if np.isfinite(e[0]))[1]
        return np.array([a, 1.0 - a])
    res = minimize(
        cost,
        np.full(N, 1.0 / N),
        method="SLSQP",
        bounds=[(0.0, 1.0)] * N,
        constraints=({"type": "eq", "fun": lambda w: np.sum(w) - 1.0},),
    )
    w = np.clip(res.x, 0.0, None)
    return w / np.sum(w)


def _weighted(estimates, w, angle_dims, infos=None) -> Gaussian:
    """sum_i w_i Y_i and the matching mean, around the first estimate (w = None: all weights 1)."""
    estimates = _estimates(estimates, None, "estimates", minimum=1)
    n = estimates[0].dim
    dims = _angle_dims(angle_dims, n)
    if infos is None:
        infos = np.stack([_information(e.cov, f"estimates[{i}].cov") for i, e in enumerate(estimates)])
    w = np.ones(len(estimates)) if w is None else w
    ref = estimates[0].mean
    Y = np.tensordot(w, infos, axes=1)
    y = sum(wi * Yi @ _deviation(e.mean, ref, dims) for wi, Yi, e in zip(w, infos, estimates, strict=True))
    return _from_information(Y, y, ref, dims, "the fused information")


def _from_information(Y, y, ref, dims, what: str) -> Gaussian:
    """The Gaussian with information Y and information vector y of the deviation from ``ref``."""
    Y = 0.5 * (Y + Y.T)
    try:
        c = cho_factor(Y)
    except LinAlgError:
        raise InputError(f"{what} is not positive definite") from None
    P = cho_solve(c, np.eye(Y.shape[0]))
    x = ref + cho_solve(c, y)
    if dims.size:
        x[dims] = wrap(x[dims])
    return Gaussian._trusted(x, 0.5 * (P + P.T))


def _deviation(x, ref, dims) -> np.ndarray:
    d = x - ref
    if dims.size:
        d[dims] = wrap(d[dims])
    return d


def _information(P: np.ndarray, name: str) -> np.ndarray:
    try:
        c = cho_factor(P)
    except LinAlgError:
        raise InputError(f"{name} is not positive definite") from None
    Y = cho_solve(c, np.eye(P.shape[0]))
    return 0.5 * (Y + Y.T)


def _gaussian(belief, name: str) -> int:
    if not isinstance(belief, Gaussian):
        raise InputError(f"{name} must be a locmap Gaussian, got {type(belief).__name__}")
    return belief.dim


def _estimates(estimates, n, name: str, minimum: int) -> list[Gaussian]:
    estimates = list(estimates)
    if len(estimates) < minimum:
        raise InputError(f"{name} must hold at least {minimum} estimate(s), got {len(estimates)}")
    for i, e in enumerate(estimates):
        _gaussian(e, f"{name}[{i}]")
    n = estimates[0].dim if n is None else n
    for i, e in enumerate(estimates):
        if e.dim != n:
            raise InputError(f"{name}[{i}] has dimension {e.dim}, expected {n}")
    return estimates


def _angle_dims(angle_dims, n: int) -> np.ndarray:
    dims = np.asarray(angle_dims, dtype=int).reshape(-1)
    if np.any((dims < 0) | (dims >= n)):
        raise InputError(f"angle_dims must index the state's {n} components, got {list(dims)}")
    return dims
