"""A generic particle filter over a user's motion function and likelihood (sequential importance resampling).

Particles are an array ``(P, n)``, weights an array ``(P,)`` summing to one. One step of the chapter's filter:

- ``predict`` draws x_i' = f(x_i, u) + w_i, w_i ~ N(0, Q): the proposal is the motion model (12.67);
- ``update`` multiplies each weight by the likelihood p(z | x_i) (12.68b) and normalizes (12.69), in
  log space so that tiny likelihoods neither underflow nor give NaN; its info holds the effective sample size
  (12.70) and the log of the measurement's likelihood log sum_i w_i p(z | x_i);
- ``resample`` draws new particles when the effective sample size falls below ``threshold * P``;
- ``estimate`` gives the weighted mean and covariance (headings averaged on the circle).

``f(x, u)`` and ``likelihood(x, z)`` may be vectorized over the particles (``(P, n)`` in, ``(P, n)`` and
``(P,)`` out) or written for one particle ``(n,)``; the latter are called once per particle (slower: write
them vectorized for thousands of particles). A sampling motion model that draws its own noise is a closure
over the generator, with ``Q=None``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

from .._checks import as_matrix, as_noise
from ..errors import InputError
from .gaussian import Gaussian
from .interfaces import evaluate_batch
from .particles import RESAMPLERS, ParticleSet

__all__ = ["PFUpdate", "ess", "estimate", "predict", "resample", "update"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


@dataclass(frozen=True)
class PFUpdate:
    """What ``update`` did: ``ess`` the effective sample size 1 / sum w_i^2 (12.70) of the new weights, and
    ``log_likelihood`` log p(z) = log sum_i w_i p(z | x_i) under the prior weights (for model comparison)."""

    ess: float
    log_likelihood: float


def predict(particles, f, u=None, Q=None, rng: np.random.Generator | None = None) -> np.ndarray:
    """Propagate the particles ``(P, n)`` through x' = f(x, u) + w, w ~ N(0, Q) drawn from ``rng``.

    ``Q`` is ``(n, n)`` (a number when n is 1) and needs ``rng``; without it f alone moves the particles.
    Returns the new particles ``(P, n)``; f's own angle wrapping is kept.
    """
    X = as_matrix(particles, "particles")
    P, n = X.shape
    moved = evaluate_batch(f, X, (n,), "f", u)
    if Q is None:
        return moved
    Q = as_noise(Q, "Q", n)
    if rng is None:
        raise InputError("Q needs a random generator: pass rng=np.random.default_rng(seed)")
    return moved + rng.multivariate_normal(np.zeros(n), Q, size=P, method="cholesky")


def update(weights, likelihood, particles, z, log: bool = False) -> tuple[np.ndarray, PFUpdate]:
    """Reweight by the measurement ``z``: w_i <- w_i p(z | x_i) / sum_j w_j p(z | x_j), (12.68b)-(12.69).

    ``likelihood(particles, z)`` returns p(z | x_i) for each particle ``(P,)`` (non-negative), or with
    ``log=True`` its logarithm (which may be -inf). Returns the normalized weights and a ``PFUpdate``.
    Raises InputError when every particle has zero likelihood (the filter has lost track: resample from a
    wider prior).
    """
    X = as_matrix(particles, "particles")
    w = _weights(weights, X.shape[0])
    values = evaluate_batch(likelihood, X, (), "likelihood", z)
    if log:
        if np.any(np.isnan(values)) or np.any(values == np.inf):
            raise InputError("the log-likelihood holds NaN or +inf")
        ll = values
    else:
        if not (np.all(values >= 0.0) and np.all(np.isfinite(values))):
            raise InputError("the likelihood must be finite and non-negative (log=True for log-likelihoods)")
        with np.errstate(divide="ignore"):
            ll = np.log(values)
    with np.errstate(divide="ignore"):
        lw = np.log(w) + ll
    total = logsumexp(lw)
    if not np.isfinite(total):
        raise InputError("the measurement has zero likelihood under every particle with positive weight")
    new = np.exp(lw - total)
    return new, PFUpdate(ess(new), float(total))


def resample(
    particles,
    weights,
    rng: np.random.Generator,
    method: str = "systematic",
    threshold: float = 0.5,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Resample when the effective sample size falls below ``threshold * P`` (1 always resamples).

    Returns ``(particles, weights, resampled)``: the drawn particles with equal weights 1/P, or the inputs
    unchanged. ``method`` is one of multinomial, stratified, systematic, residual
    (``locmap.estimation.particles``).
    """
    X = as_matrix(particles, "particles")
    w = _weights(weights, X.shape[0])
    if method not in RESAMPLERS:
        raise InputError(f"method must be one of {', '.join(RESAMPLERS)}, got {method!r}")
    if not 0.0 <= threshold <= 1.0:
        raise InputError(f"threshold must lie in [0, 1], got {threshold}")
    if threshold < 1.0 and not ess(w) < threshold * len(w):
        return X, w, False
    idx = RESAMPLERS[method](w, rng)
    return X[idx], np.full(len(w), 1.0 / len(w)), True


def estimate(particles, weights, angle_dims=()) -> Gaussian:
    """The weighted mean and covariance of the particles as a Gaussian; the components in ``angle_dims``
    [rad] are averaged on the circle (``ParticleSet.mean`` / ``ParticleSet.cov``)."""
    X = as_matrix(particles, "particles")
    w = _weights(weights, X.shape[0])
    with np.errstate(divide="ignore"):
        cloud = ParticleSet(X, np.log(w))
    return Gaussian(cloud.mean(angle_dims), cloud.cov(angle_dims))


def ess(weights) -> float:
    """Effective sample size 1 / sum w_i^2 of normalized weights (12.70)."""
    w = np.asarray(weights, dtype=float)
    w = w / np.sum(w)
    return float(1.0 / np.dot(w, w))


def _weights(weights, size: int) -> np.ndarray:
    w = np.asarray(weights, dtype=float)
    if w.shape != (size,):
        raise InputError(f"weights must have shape ({size},) (one per particle), got {w.shape}")
    if not (np.all(w >= 0.0) and np.all(np.isfinite(w)) and np.sum(w) > 0.0):
        raise InputError("weights must be finite, non-negative and not all zero")
    return w / np.sum(w)
