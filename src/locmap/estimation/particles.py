"""A weighted particle set held in log-weights, its moments and effective sample size, and resampling.

The particle filter of the chapter (sequential importance resampling) weights each particle by the measurement
likelihood (12.68b), normalizes the weights (12.69), estimates the effective sample size (12.70) and resamples
when it falls below a threshold. Weights are kept as logarithms so that extreme likelihoods (log-likelihoods
of -1e5, say) neither underflow to zero nor produce NaN; they are normalized with log-sum-exp.

The resamplers take normalized or unnormalized weights ``(P,)`` and return the indices ``(M,)`` of the drawn
particles (``M = P`` unless ``size`` says otherwise). Each is unbiased: particle i has on average ``M w_i``
offspring. All are vectorized (offspring counts from the cumulative weights, no Python loop over particles)
and draw their randomness from an explicit ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

from .._checks import as_matrix
from ..errors import InputError
from ..geometry.angles import wrap

__all__ = ["ParticleSet", "RESAMPLERS", "multinomial", "resample", "residual", "stratified", "systematic"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


@dataclass(frozen=True)
class ParticleSet:
    """Particles ``states (P, n)`` with log-weights ``log_weights (P,)`` (unnormalized, natural log).

    A log-weight of ``-inf`` is a particle of zero weight; at least one weight must be positive.
    """

    states: np.ndarray
    log_weights: np.ndarray

    def __post_init__(self):
        states = as_matrix(self.states, "states")
        lw = np.asarray(self.log_weights, dtype=float)
        if lw.shape != (states.shape[0],):
            raise InputError(f"log_weights must have shape ({states.shape[0]},), got {lw.shape}")
        if np.any(np.isnan(lw)) or np.any(lw == np.inf):
            raise InputError("log_weights contains NaN or +inf")
        if not np.any(np.isfinite(lw)):
            raise InputError("log_weights is -inf everywhere: at least one particle needs a positive weight")
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "log_weights", lw)

    @classmethod
    def uniform(cls, states) -> ParticleSet:
        """Equally weighted particles ``states (P, n)``."""
        states = as_matrix(states, "states")
        return cls(states, np.full(states.shape[0], -np.log(states.shape[0])))

    @property
    def size(self) -> int:
        """The number of particles P."""
        return self.states.shape[0]

    @property
    def dim(self) -> int:
        """The state dimension n."""
        return self.states.shape[1]

    @property
    def weights(self) -> np.ndarray:
        """Normalized weights ``(P,)`` summing to one (12.69), computed by log-sum-exp."""
        return np.exp(self.log_weights - logsumexp(self.log_weights))

    @property
    def ess(self) -> float:
        """Effective sample size 1 / sum w_i^2 (12.70): P for equal weights, 1 when one particle holds all."""
        w = self.weights
        return float(1.0 / np.dot(w, w))

    def mean(self, angle_dims=()) -> np.ndarray:
        """Weighted mean ``(n,)``; the components in ``angle_dims`` [rad] are averaged on the circle.

        A circular mean is atan2(sum w sin, sum w cos), wrapped to [-pi, pi).
        """
        dims = _angle_dims(angle_dims, self.dim)
        w = self.weights
        out = w @ self.states
        if dims.size:
            a = self.states[:, dims]
            out[dims] = wrap(np.arctan2(w @ np.sin(a), w @ np.cos(a)))
        return out

    def cov(self, angle_dims=()) -> np.ndarray:
        """Weighted covariance ``(n, n)``: sum_i w_i d_i d_i^T with d_i the deviation from the weighted mean.

        Headings (``angle_dims``) deviate by wrap(x - circular mean), recentred on their weighted mean, so a
        cloud straddling the +-pi seam has the covariance of its unwrapped values. The weights are used as
        probabilities (no small-sample correction).
        """
        dims = _angle_dims(angle_dims, self.dim)
        w = self.weights
        d = self.states - self.mean(dims)
        if dims.size:
            d[:, dims] = wrap(d[:, dims])
            d[:, dims] -= w @ d[:, dims]
        c = (d * w[:, None]).T @ d
        return 0.5 * (c + c.T)

    def reweight(self, log_likelihood) -> ParticleSet:
        """Multiply each weight by its likelihood (12.68b): log w_i += log p(z | x_i), then renormalize.

        ``log_likelihood (P,)`` may hold ``-inf`` (impossible particles) but not NaN or +inf. The result's
        log-weights are normalized (their log-sum-exp is 0), so repeated updates stay bounded.
        """
        ll = np.asarray(log_likelihood, dtype=float)
        if ll.shape != (self.size,):
            raise InputError(f"log_likelihood must have shape ({self.size},), got {ll.shape}")
        if np.any(np.isnan(ll)) or np.any(ll == np.inf):
            raise InputError("log_likelihood contains NaN or +inf")
        lw = self.log_weights + ll
        if not np.any(np.isfinite(lw)):
            raise InputError("the measurement has zero likelihood under every particle with positive weight")
        return _trusted(self.states, lw - logsumexp(lw))


def multinomial(weights, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
    """Multinomial resampling: M independent draws from the weights; offspring variance M w (1 - w).

    The offspring counts are drawn at once from the multinomial distribution; the indices come out sorted.
    """
    w = _weights(weights)
    m = _size(size, w.shape[0])
    return _repeat(rng.multinomial(m, w / np.sum(w)))


def stratified(weights, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
    """Stratified resampling: one uniform draw (j + u_j)/M in each stratum [j/M, (j+1)/M) of the cumulative
    weights."""
    w = _weights(weights)
    m = _size(size, w.shape[0])
    x = _scaled_cumulative(w, m)
    u = np.append(rng.random(m), 1.0)
    # Below x/M lie the points of the strata j < floor(x), and that of stratum floor(x) if u_j < frac(x).
    j = np.floor(x).astype(np.int64)
    return _repeat_below(j + (u[j] < x - j))


def systematic(weights, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
    """Systematic resampling: the M points (j + u)/M with one uniform u.

    Particle i gets floor(M w_i) or ceil(M w_i) offspring, the lowest variance of the four schemes.
    """
    w = _weights(weights)
    m = _size(size, w.shape[0])
    x = _scaled_cumulative(w, m)
    # Below x/M lie ceil(x - u) of the points.
    x -= rng.random()
    return _repeat_below(np.ceil(x, out=x).astype(np.int64))


def residual(weights, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
    """Residual resampling: floor(M w_i) copies of particle i deterministically, the rest multinomially.

    The R = M - sum floor(M w_i) remaining draws use the residual weights M w_i - floor(M w_i).
    """
    w = _weights(weights)
    m = _size(size, w.shape[0])
    scaled = m * (w / np.sum(w))
    copies = np.floor(scaled)
    rest = m - int(np.sum(copies))
    counts = copies.astype(np.int64)
    if rest > 0:
        frac = scaled - copies
        counts += rng.multinomial(rest, frac / np.sum(frac))
    return _repeat(counts)


RESAMPLERS = {
    "multinomial": multinomial,
    "stratified": stratified,
    "systematic": systematic,
    "residual": residual,
}


def resample(
    pset: ParticleSet, rng: np.random.Generator, method: str = "systematic", threshold: float = 0.5
) -> tuple[ParticleSet, bool]:
    """Resample when the effective sample size (12.70) falls below ``threshold * P``.

    Returns the set and whether it resampled. A resampled set holds the drawn particles with uniform weights
    1/P (the chapter's resampling phase); otherwise ``pset`` itself is returned. ``method`` is one of
    multinomial, stratified, systematic, residual; ``threshold`` lies in [0, 1] (0 never resamples).
    """
    if method not in RESAMPLERS:
        raise InputError(f"method must be one of {', '.join(RESAMPLERS)}, got {method!r}")
    if not 0.0 <= threshold <= 1.0:
        raise InputError(f"threshold must lie in [0, 1], got {threshold}")
    if not pset.ess < threshold * pset.size:
        return pset, False
    idx = RESAMPLERS[method](pset.weights, rng)
    return _trusted(pset.states[idx], np.full(pset.size, -np.log(pset.size))), True


def _trusted(states: np.ndarray, log_weights: np.ndarray) -> ParticleSet:
    """Build a ParticleSet without validation, for results valid by construction."""
    p = object.__new__(ParticleSet)
    object.__setattr__(p, "states", states)
    object.__setattr__(p, "log_weights", log_weights)
    return p


def _angle_dims(angle_dims, n: int) -> np.ndarray:
    dims = np.atleast_1d(np.asarray(angle_dims, dtype=int))
    if dims.ndim != 1 or np.any(dims < 0) or np.any(dims >= n):
        raise InputError(f"angle_dims must be indices of state components in [0, {n}), got {angle_dims!r}")
    return dims


def _weights(weights) -> np.ndarray:
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1 or w.shape[0] == 0:
        raise InputError(f"weights must be a non-empty 1-D array, got shape {w.shape}")
    lo, hi = np.min(w), np.max(w)
    if not (lo >= 0.0 and hi < np.inf):  # also catches NaN
        raise InputError("weights must be finite and non-negative")
    if hi == 0.0:
        raise InputError("weights are zero everywhere")
    return w


def _size(size: int | None, p: int) -> int:
    if size is None:
        return p
    if int(size) != size or size < 1:
        raise InputError(f"size must be a positive integer, got {size!r}")
    return int(size)


def _scaled_cumulative(w: np.ndarray, m: int) -> np.ndarray:
    """M times the cumulative normalized weights, the last exactly M."""
    c = np.cumsum(w)
    c *= m / c[-1]
    c[-1] = m
    return c


def _repeat(counts: np.ndarray) -> np.ndarray:
    """Indices of the particles, particle i repeated counts[i] times."""
    return np.repeat(np.arange(counts.shape[0]), counts)


def _repeat_below(below: np.ndarray) -> np.ndarray:
    """Indices from cumulative counts (below[i] drawn points lie below the i-th cumulative weight, the last
    being M): drawn point j is the number of particles i with below[i] <= j."""
    m = int(below[-1])
    return np.cumsum(np.bincount(below, minlength=m + 1)[:m])
