"""The information filter: the Kalman filter (12.5)-(12.8) in the information form.

The belief is carried as the information matrix Y = P^-1 and the information vector y = P^-1 x. The update is
additive (Y += H^T R^-1 H, y += H^T R^-1 z), so independent measurements fuse by summation, and Y = 0 stands
for no prior knowledge at all, which the covariance form cannot express.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError, cho_factor, cho_solve

from .._checks import as_covariance, as_matrix, as_noise, as_vector
from ..errors import InputError
from .gaussian import Gaussian

__all__ = ["InformationBelief", "predict", "to_gaussian", "to_information", "update"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


@dataclass(frozen=True)
class InformationBelief:
    """A Gaussian in information form: ``y = P^-1 x`` ``(n,)`` and ``Y = P^-1`` ``(n, n)``, symmetric.

    Construction checks shapes, finite values and symmetry; Y may be singular (zero information in some
    directions) until enough measurements arrive.
    """

    y: np.ndarray
    Y: np.ndarray

    def __post_init__(self):
        y = as_vector(self.y, "y")
        Y = as_covariance(self.Y, "Y", y.shape[0])
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "Y", Y)

    @property
    def dim(self) -> int:
        return self.y.shape[0]

    @classmethod
    def _trusted(cls, y: np.ndarray, Y: np.ndarray) -> InformationBelief:
        b = object.__new__(cls)
        object.__setattr__(b, "y", y)
        object.__setattr__(b, "Y", Y)
        return b


def to_information(belief: Gaussian) -> InformationBelief:
    """Y = P^-1 and y = P^-1 x of a Gaussian with positive definite covariance."""
    if not isinstance(belief, Gaussian):
        raise InputError(f"belief must be a locmap Gaussian, got {type(belief).__name__}")
    c = _cholesky(belief.cov, "the belief's covariance")
    Y = _sym(cho_solve(c, np.eye(belief.dim)))
    return InformationBelief._trusted(Y @ belief.mean, Y)


def to_gaussian(info: InformationBelief) -> Gaussian:
    """The covariance form: P = Y^-1, x = Y^-1 y (needs Y positive definite, i.e. the whole state known)."""
    _check_info(info)
    c = _cholesky(info.Y, "the information matrix Y (the state is not yet fully determined)")
    return Gaussian._trusted(cho_solve(c, info.y), _sym(cho_solve(c, np.eye(info.dim))))


def predict(info: InformationBelief, F, Q, B=None, u=None) -> InformationBelief:
    """Time update in information form, the same belief as ``kalman.predict`` without inverting Y.

    With M = F^-T Y F^-1 and C = M (M + Q^-1)^-1: Y- = M - C M and y- = (I - C) F^-T y + Y- B u.
    This is (F Y^-1 F^T + Q)^-1 by the matrix inversion lemma, valid for singular Y; F and Q must be
    invertible.
    """
    n = _check_info(info)
    F = as_matrix(F, "F", (n, n))
    Q = as_noise(Q, "Q", n)
    if np.linalg.cond(F) > 1e12:
        raise InputError("the information-form prediction needs an invertible F")
    Q_inv = cho_solve(_cholesky(Q, "Q (the information-form prediction needs Q invertible)"), np.eye(n))
    F_inv_T = np.linalg.inv(F).T
    M = _sym(F_inv_T @ info.Y @ F_inv_T.T)
    C = np.linalg.solve(M + Q_inv, M).T
    Y = _sym(M - C @ M)
    y = F_inv_T @ info.y
    y = y - C @ y
    if u is not None:
        if B is None:
            raise InputError("u was given without B")
        B = as_matrix(B, "B", (n, None))
        y = y + Y @ (B @ as_vector(u, "u", B.shape[1]))
    return InformationBelief._trusted(y, Y)


def update(info: InformationBelief, z, H, R) -> InformationBelief:
    """Measurement update in information form: Y+ = Y + H^T R^-1 H, y+ = y + H^T R^-1 z."""
    n = _check_info(info)
    H = as_matrix(H, "H", (None, n))
    z = as_vector(z, "z", H.shape[0])
    R = as_noise(R, "R", H.shape[0])
    c = _cholesky(R, "R")
    R_inv_H = cho_solve(c, H)
    return InformationBelief._trusted(info.y + R_inv_H.T @ z, _sym(info.Y + H.T @ R_inv_H))


def _check_info(info) -> int:
    if not isinstance(info, InformationBelief):
        raise InputError(f"info must be an InformationBelief, got {type(info).__name__}")
    return info.dim


def _cholesky(A: np.ndarray, what: str):
    try:
        return cho_factor(A)
    except LinAlgError:
        raise InputError(f"{what} is not positive definite") from None


def _sym(A: np.ndarray) -> np.ndarray:
    return 0.5 * (A + A.T)
