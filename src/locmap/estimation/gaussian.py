"""A Gaussian belief and the diagnostics every update returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_covariance, as_vector
from ..errors import InputError

__all__ = ["Gaussian", "UpdateInfo"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


@dataclass(frozen=True)
class Gaussian:
    """A Gaussian belief N(mean, cov) over an ``n``-dimensional state.

    ``mean`` is ``(n,)`` and ``cov`` is ``(n, n)``. Construction checks shapes, finite values and symmetry
    (O(n^2)); ``check()`` adds the O(n^3) positive-definiteness test, to be called on request only.
    """

    mean: np.ndarray
    cov: np.ndarray

    def __post_init__(self):
        mean = as_vector(self.mean, "mean")
        cov = as_covariance(self.cov, "cov", mean.shape[0])
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "cov", cov)

    @property
    def dim(self) -> int:
        return self.mean.shape[0]

    @property
    def std(self) -> np.ndarray:
        """Marginal standard deviations, ``(n,)``."""
        return np.sqrt(np.diag(self.cov))

    def check(self) -> Gaussian:
        """Raise InputError unless the covariance is positive definite; return self."""
        try:
            np.linalg.cholesky(self.cov)
        except np.linalg.LinAlgError:
            raise InputError("cov is not positive definite") from None
        return self

    @classmethod
    def _trusted(cls, mean: np.ndarray, cov: np.ndarray) -> Gaussian:
        """Build without validation: for estimators whose output is valid by construction (hot paths: the
        fields are set directly, skipping the frozen dataclass's per-field ``__setattr__``)."""
        g = object.__new__(cls)
        g.__dict__.update(mean=mean, cov=cov)
        return g


@dataclass(frozen=True)
class UpdateInfo:
    """What a measurement update did, for diagnosis.

    ``innovation`` is z - h(x) (angles wrapped), ``S`` its covariance, ``K`` the gain, ``nis`` the normalized
    innovation squared nu^T S^-1 nu, ``log_likelihood`` log N(nu; 0, S), and ``accepted`` False when the
    chi-square gate rejected the measurement (the belief is then returned unchanged).
    """

    innovation: np.ndarray
    S: np.ndarray
    K: np.ndarray
    nis: float
    log_likelihood: float
    accepted: bool

    @classmethod
    def _trusted(cls, innovation, S, K, nis, log_likelihood, accepted) -> UpdateInfo:
        """Build without the frozen dataclass's per-field ``__setattr__``, for estimators' hot paths."""
        info = object.__new__(cls)
        info.__dict__.update(
            innovation=innovation, S=S, K=K, nis=nis, log_likelihood=log_likelihood, accepted=accepted
        )
        return info
