"""Monte Carlo localization (MCL): a particle filter over poses against a known map.

Sequential importance resampling as in the chapter: each particle is moved by the motion model with its own
sample of the input noise (the proposal of (12.68b)), reweighted by the measurement likelihood p(z | x_i),
the weights normalized (12.69), and the set resampled when the effective sample size (12.70) falls below
``resample_threshold * P``. Global localization starts from a uniform prior over the map's extent.

Two additions, both optional:

- KLD sampling (Fox 2003): at each resampling the new particle count is the number that bounds, with
  probability 1 - delta, the Kullback-Leibler divergence between the particle approximation and the posterior
  by epsilon, given the number k of histogram bins (of size ``kld_bin``) the posterior occupies:
  n = (k - 1) / (2 eps) * (1 - 2 / (9 (k - 1)) + sqrt(2 / (9 (k - 1))) z_{1 - delta})^3, clipped to
  [n_min, n_max]. Here k is counted once on the weighted set (bins holding positive weight) rather than
  while drawing, so the count is fixed before one vectorized resampling.
- Recovery from kidnapping (augmented MCL, Thrun et al. 2005): short- and long-term averages w_fast, w_slow of
  the per-measurement likelihood; at resampling a fraction max(0, 1 - w_fast / w_slow) of the particles is
  replaced by draws from the uniform prior, and both averages restart from the next measurement.

States are ``(P, n)`` with the pose ``[x, y, theta]`` first [m, m, rad]; extra components (a calibration) may
follow and are carried along by the motion model. Everything is vectorized over particles and measurements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp
from scipy.stats import norm

from .._checks import as_covariance, as_matrix
from ..errors import InputError
from ..estimation.particles import RESAMPLERS, ParticleSet
from ..geometry.angles import wrap
from ..models.motion import Unicycle

_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class MCLBelief:
    """The particle set and the likelihood averages ``w_slow``, ``w_fast`` of kidnapping recovery (0:
    unset)."""

    particles: ParticleSet
    w_slow: float = 0.0
    w_fast: float = 0.0

    def mean(self) -> np.ndarray:
        """Weighted mean ``(n,)``, the heading (component 2) averaged on the circle."""
        return self.particles.mean(angle_dims=(2,))

    def cov(self) -> np.ndarray:
        """Weighted covariance ``(n, n)`` with the heading deviations wrapped."""
        return self.particles.cov(angle_dims=(2,))


@dataclass(frozen=True)
class UpdateStats:
    """What a measurement update did: the log of the mean likelihood per measurement ``log_likelihood``,
    the effective sample size ``ess`` after it, and the number of measurements ``count``."""

    log_likelihood: float
    ess: float
    count: int


@dataclass(frozen=True)
class MCL:
    """The filter's settings. ``extent`` = (xmin, xmax, ymin, ymax) [m] bounds the uniform prior.

    ``resample_threshold`` in [0, 1]: resample when ESS < threshold * P; ``method`` a resampler of
    ``locmap.estimation.particles``. ``kld`` enables KLD-adaptive sizes with ``kld_epsilon``, ``kld_delta``,
    ``kld_bin`` (x, y, theta bin sizes [m, m, rad]) within [``n_min``, ``n_max``]. ``alpha_slow`` <
    ``alpha_fast`` are the averaging rates of kidnapping recovery (``alpha_fast`` 0 disables injection).
    """

    extent: tuple[float, float, float, float]
    resample_threshold: float = 0.5
    method: str = "systematic"
    kld: bool = False
    kld_epsilon: float = 0.05
    kld_delta: float = 0.01
    kld_bin: tuple[float, float, float] = (0.25, 0.25, math.radians(15.0))
    n_min: int = 100
    n_max: int = 100000
    alpha_slow: float = 0.001
    alpha_fast: float = 0.0

    def __post_init__(self):
        ext = np.asarray(self.extent, dtype=float)
        if ext.shape != (4,) or not np.all(np.isfinite(ext)) or not (ext[0] < ext[1] and ext[2] < ext[3]):
            raise InputError(f"extent must be (xmin, xmax, ymin, ymax) with min < max, got {self.extent!r}")
        object.__setattr__(self, "extent", tuple(ext.tolist()))
        if self.method not in RESAMPLERS:
            raise InputError(f"method must be one of {', '.join(RESAMPLERS)}, got {self.method!r}")
        if not 0.0 <= self.resample_threshold <= 1.0:
            raise InputError(f"resample_threshold must lie in [0, 1], got {self.resample_threshold}")
        if not (0.0 < self.kld_epsilon and 0.0 < self.kld_delta < 1.0):
            raise InputError("kld_epsilon must be positive and kld_delta in (0, 1)")
        if np.shape(self.kld_bin) != (3,) or np.any(np.asarray(self.kld_bin) <= 0):
            raise InputError(f"kld_bin must be three positive sizes [m, m, rad], got {self.kld_bin!r}")
        if not 1 <= self.n_min <= self.n_max:
            raise InputError(f"need 1 <= n_min <= n_max, got {self.n_min}, {self.n_max}")
        if not 0.0 <= self.alpha_slow <= 1.0 or not 0.0 <= self.alpha_fast <= 1.0:
            raise InputError("alpha_slow and alpha_fast must lie in [0, 1]")
        if self.alpha_fast and not self.alpha_slow < self.alpha_fast:
            raise InputError("alpha_slow must be smaller than alpha_fast")

    def uniform(self, n: int, rng: np.random.Generator, extra=None) -> MCLBelief:
        """Global localization: ``n`` equally weighted poses uniform over the extent and all headings.

        ``extra`` (n_extra, 2) gives (low, high) bounds of uniform draws for components after the pose.
        """
        return MCLBelief(ParticleSet.uniform(uniform_states(self.extent, n, rng, extra)))

    def predict(self, belief: MCLBelief, model, u, u_cov, rng: np.random.Generator) -> MCLBelief:
        """Move every particle by ``model`` with its own input sample (12.68b); weights unchanged."""
        p = belief.particles
        states = sample_motion(p.states, model, u, u_cov, rng)
        return MCLBelief(ParticleSet(states, p.log_weights), belief.w_slow, belief.w_fast)

    def update(self, belief: MCLBelief, log_likelihood, count: int = 1) -> tuple[MCLBelief, UpdateStats]:
        """Reweight by ``log_likelihood (P,)`` of ``count`` measurements (12.68b), normalize (12.69).

        The mean likelihood sum_i w_i p(z | x_i), per measurement (its count-th root), updates w_slow and
        w_fast. A measurement impossible under every particle leaves the weights as they were.
        """
        p = belief.particles
        ll = np.asarray(log_likelihood, dtype=float)
        if ll.shape != (p.size,):
            raise InputError(f"log_likelihood must have shape ({p.size},), got {ll.shape}")
        joint = p.log_weights + ll
        total = logsumexp(joint)
        if not np.isfinite(total):
            return belief, UpdateStats(-np.inf, p.ess, count)
        per = total / max(count, 1)
        w = math.exp(max(per, -700.0))
        w_slow = w if belief.w_slow == 0.0 else belief.w_slow + self.alpha_slow * (w - belief.w_slow)
        w_fast = w if belief.w_fast == 0.0 else belief.w_fast + self.alpha_fast * (w - belief.w_fast)
        out = ParticleSet(p.states, joint - total)
        return MCLBelief(out, w_slow, w_fast), UpdateStats(per, out.ess, count)

    def resample(
        self, belief: MCLBelief, rng: np.random.Generator, extra=None, force: bool = False
    ) -> tuple[MCLBelief, bool]:
        """Resample when ESS < threshold * P (or ``force``): to the KLD size when enabled, with uniform
        particles injected in proportion max(0, 1 - w_fast / w_slow). Returns the belief and whether it
        resampled."""
        p = belief.particles
        if not force and not p.ess < self.resample_threshold * p.size:
            return belief, False
        w = p.weights
        n = kld_size(p.states, w, self.kld_bin, self.kld_epsilon, self.kld_delta, self.n_min, self.n_max)
        n = n if self.kld else p.size
        inject = 0
        if self.alpha_fast and belief.w_slow > 0.0:
            inject = int(rng.binomial(n, max(0.0, 1.0 - belief.w_fast / belief.w_slow)))
        idx = RESAMPLERS[self.method](w, rng, size=n - inject) if inject < n else np.empty(0, dtype=int)
        states = p.states[idx]
        if inject:
            states = np.concatenate([states, uniform_states(self.extent, inject, rng, extra)])
        ws, wf = (0.0, 0.0) if inject else (belief.w_slow, belief.w_fast)  # averages restart after injecting
        return MCLBelief(ParticleSet(states, np.full(n, -math.log(n))), ws, wf), True


@dataclass(frozen=True)
class TurnScaledUnicycle:
    """The unicycle with a per-particle turn-rate scale k as a fourth state: x = [x, y, theta, k].

    Input ``u = [ds, dtheta, dk]`` (commanded travel [m] and turn [rad], and the random-walk step of k): k'
    = k + dk, then the pose moves by ``locmap.models.motion.Unicycle`` with [ds, k' dtheta]. For robots that
    turn by a persistent fraction of the commanded rate (MR.CLAM); the particles estimate k as they run.
    """

    base: Unicycle = Unicycle()

    def f(self, x, u) -> np.ndarray:
        """Next states ``(..., 4)`` from states ``(..., 4)`` and inputs ``(..., 3)``."""
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        if x.shape[-1] != 4 or u.shape[-1] != 3:
            raise InputError(f"x must be (..., 4) and u (..., 3), got {x.shape} and {u.shape}")
        k = x[..., 3] + u[..., 2]
        pose = self.base.f(x[..., :3], np.stack([u[..., 0], k * u[..., 1]], axis=-1))
        return np.concatenate([pose, k[..., None]], axis=-1)


def uniform_states(extent, n: int, rng: np.random.Generator, extra=None) -> np.ndarray:
    """``n`` poses ``(n, 3 + n_extra)`` uniform over ``extent`` (xmin, xmax, ymin, ymax) and headings in
    [-pi, pi), followed by components uniform within ``extra`` (n_extra, 2) rows (low, high)."""
    if int(n) != n or n < 1:
        raise InputError(f"the particle count must be a positive integer, got {n!r}")
    xmin, xmax, ymin, ymax = extent
    lo = [xmin, ymin, -math.pi]
    hi = [xmax, ymax, math.pi]
    if extra is not None:
        e = as_matrix(extra, "extra", (None, 2))
        lo += e[:, 0].tolist()
        hi += e[:, 1].tolist()
    return rng.uniform(lo, hi, size=(int(n), len(lo)))


def sample_motion(states, model, u, u_cov, rng: np.random.Generator) -> np.ndarray:
    """Draw x_i' ~ p(x' | x_i, u), the proposal of (12.68b): x_i' = f(x_i, u + w_i), w_i ~ N(0, U).

    ``states (P, n)``, input ``u (m,)``, its covariance ``u_cov (m, m)``; ``model.f`` must take a batch of
    states and of inputs. Returns ``(P, n)``.
    """
    u = np.asarray(u, dtype=float)
    if u.ndim != 1:
        raise InputError(f"u must be a 1-D input, got shape {u.shape}")
    U = as_covariance(u_cov, "u_cov", u.shape[0])
    d = np.sqrt(np.diag(U))
    if np.count_nonzero(U - np.diag(np.diag(U))):
        L = np.linalg.cholesky(U)
        noise = rng.standard_normal((states.shape[0], u.shape[0])) @ L.T
    else:
        noise = rng.standard_normal((states.shape[0], u.shape[0])) * d
    return model.f(states, u + noise)


def point_log_likelihood(
    states, sensor, landmarks, z, R, p_outlier: float = 0.0, outlier_density: float = 1.0
) -> np.ndarray:
    """log p(z | x_i) ``(P,)`` of M independent readings ``z (M, k)`` of landmarks ``(M, 2)``.

    Each reading is N(h(x_i, l_j), R) (``sensor.h`` of a point sensor of ``locmap.models.sensors``, residual
    by ``sensor.residual``, so bearings wrap), or with probability ``p_outlier`` an outlier of density
    ``outlier_density`` (per unit of measurement space, e.g. 1 / (max_range * 2 pi)). Evaluated for all P x M
    pairs at once.
    """
    lm = as_matrix(landmarks, "landmarks", (None, 2))
    z = as_matrix(z, "z", (lm.shape[0], None))
    k = z.shape[1]
    R = as_covariance(R, "R", k)
    if not 0.0 <= p_outlier < 1.0:
        raise InputError(f"p_outlier must lie in [0, 1), got {p_outlier}")
    L = np.linalg.cholesky(R)
    nu = sensor.residual(z, sensor.h(states[:, None, :3], lm))  # (P, M, k)
    if np.count_nonzero(L - np.diag(np.diag(L))):
        white = np.linalg.solve(L, nu[..., None])[..., 0]
    else:
        white = nu / np.diag(L)
    ll = -0.5 * np.einsum("pmk,pmk->pm", white, white) - (np.sum(np.log(np.diag(L))) + 0.5 * k * _LOG_2PI)
    if p_outlier > 0.0:
        ll = np.logaddexp(ll + math.log1p(-p_outlier), math.log(p_outlier * outlier_density))
    return ll.sum(axis=1)


def kld_size(states, weights, bin_size, epsilon: float, delta: float, n_min: int, n_max: int) -> int:
    """The KLD-sampling particle count for the posterior ``states (P, >=3)`` with ``weights (P,)``.

    k = the number of (x, y, theta) bins of ``bin_size`` holding positive weight; n from the Wilson-Hilferty
    approximation of the chi-square quantile (module docstring), clipped to [n_min, n_max].
    """
    keep = np.asarray(weights) > 0.0
    pose = np.asarray(states)[keep, :3]
    cells = np.floor(np.column_stack([pose[:, :2], wrap(pose[:, 2])]) / np.asarray(bin_size)).astype(np.int64)
    k = np.unique(cells, axis=0).shape[0]
    if k <= 1:
        return int(n_min)
    z = norm.ppf(1.0 - delta)
    a = 2.0 / (9.0 * (k - 1))
    n = (k - 1) / (2.0 * epsilon) * (1.0 - a + math.sqrt(a) * z) ** 3
    return int(np.clip(math.ceil(n), n_min, n_max))
