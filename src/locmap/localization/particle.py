"""Monte Carlo localization (MCL): a particle filter over poses against a known map.

Sequential importance resampling as in the chapter: each particle is moved by the motion model with its own
sample of the input noise (the proposal of (12.68b)), reweighted by the measurement likelihood p(z | x_i),
the weights normalized (12.69), and the set resampled when the effective sample size (12.70) falls below
``resample_threshold * P``. Global localization starts from a uniform prior over the map's extent.

Additions, all optional:

- KLD sampling (Fox 2003): at each resampling the new particle count is the number that bounds, with
  probability 1 - delta, the Kullback-Leibler divergence between the particle approximation and the posterior
  by epsilon, given the number k of histogram bins (of size ``kld_bin``) the posterior occupies:
  n = (k - 1) / (2 eps) * (1 - 2 / (9 (k - 1)) + sqrt(2 / (9 (k - 1))) z_{1 - delta})^3, clipped to
  [n_min, n_max]. Here k is counted once on the weighted set (bins holding positive weight) rather than
  while drawing, so the count is fixed before one vectorized resampling.
- Recovery from kidnapping (augmented MCL, Thrun et al. 2005): short- and long-term averages w_fast, w_slow of
  the per-measurement likelihood; at resampling a fraction max(0, 1 - w_fast / w_slow) of the particles is
  replaced by draws from the uniform prior (with ``inject_ratio`` r < 1: max(0, 1 - w_fast / (r w_slow)), so
  the ordinary scatter of real likelihoods does not inject). The averages start as plain means of the first
  updates, so neither rests on the first, possibly tiny, likelihood of a uniform prior.

- Regularized resampling (Musso, Oudjane and Le Gland 2001): the resampled poses are jittered by a Gaussian
  kernel of the weighted pose covariance (``kernel_jitter``), so duplicated particles do not collapse the
  cloud when the likelihood is sharp against a few hundred particles.
- Rao-Blackwellized sensor calibration (``calibrated_update``, ``propagate_calibration``): a range-bearing
  reading is linear in the calibration given the pose, so each particle carries the mean of a Gaussian over
  it and is weighted by the marginal likelihood, with the calibration and correlated errors integrated out.
- ``CalibratedUnicycle``: the EKF's calibrated command model (``locmap.localization.calibration``) sampled
  per particle.

States are ``(P, n)`` with the pose ``[x, y, theta]`` first [m, m, rad]; extra components (a calibration) may
follow and are carried along by the motion model. Everything is vectorized over particles and measurements.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp
from scipy.stats import norm

from .._checks import as_covariance, as_matrix
from ..errors import InputError
from ..estimation.particles import RESAMPLERS, ParticleSet
from ..geometry.angles import wrap
from ..models.motion import Unicycle
from ..models.sensors import RangeBearing
from .calibration import SPIN_SPEED, STILL_RATE, SensorCalibration

__all__ = [
    "CalibratedUnicycle",
    "CommandStep",
    "MCL",
    "MCLBelief",
    "ReadingUpdate",
    "UpdateStats",
    "calibrated_update",
    "kernel_jitter",
    "kld_size",
    "point_log_likelihood",
    "propagate_calibration",
    "reading_states",
    "sample_motion",
    "uniform_states",
]

_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class MCLBelief:
    """The particle set, the likelihood averages ``w_slow``, ``w_fast`` of kidnapping recovery and the number
    of ``updates`` they average (0: unset)."""

    particles: ParticleSet
    w_slow: float = 0.0
    w_fast: float = 0.0
    updates: int = 0

    def mean(self) -> np.ndarray:
        """Weighted mean ``(n,)``, the heading (component 2) averaged on the circle."""
        return self.particles.mean(angle_dims=(2,))

    def cov(self) -> np.ndarray:
        """Weighted covariance ``(n, n)`` with the heading deviations wrapped."""
        return self.particles.cov(angle_dims=(2,))

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Weighted mean ``(3,)`` and covariance ``(3, 3)`` of the pose alone (cheaper than ``mean``, ``cov``
        of a long state)."""
        lw = self.particles.log_weights
        w = np.exp(lw - logsumexp(lw))
        x, y, th = (np.ascontiguousarray(c) for c in self.particles.states[:, :3].T)
        heading = math.atan2(w @ np.sin(th), w @ np.cos(th))
        d = [x - w @ x, y - w @ y, wrap(th - heading)]
        d[2] -= w @ d[2]
        wd = [w * c for c in d]
        cov = np.array([[a @ b for b in d] for a in wd])
        return np.array([w @ x, w @ y, heading]), 0.5 * (cov + cov.T)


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
    ``alpha_fast`` are the averaging rates of kidnapping recovery (``alpha_fast`` 0 disables injection);
    particles are injected only after ``warmup`` updates and when w_fast < ``inject_ratio`` w_slow.
    ``regularize``: after resampling, each pose moves by a draw of the Gaussian kernel of
    ``kernel_jitter`` (the regularized particle filter), so duplicates do not collapse the cloud.
    ``sampler(n, rng) -> (n, 3)``, where given, draws the uniform prior's poses instead of the extent (for
    example uniform over a grid map's free space); the injected particles come from it too.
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
    inject_ratio: float = 1.0
    warmup: int = 10
    regularize: bool = False
    sampler: Callable[[int, np.random.Generator], np.ndarray] | None = None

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
        if not 0.0 < self.inject_ratio <= 1.0:
            raise InputError(f"inject_ratio must lie in (0, 1], got {self.inject_ratio}")
        if int(self.warmup) != self.warmup or self.warmup < 0:
            raise InputError(f"warmup must be a non-negative integer, got {self.warmup!r}")

    def uniform(self, n: int, rng: np.random.Generator, extra=None) -> MCLBelief:
        """Global localization: ``n`` equally weighted poses uniform over the extent and all headings.

        ``extra`` (n_extra, 2) gives (low, high) bounds of uniform draws for components after the pose.
        """
        return MCLBelief(ParticleSet.uniform(self.prior(n, rng, extra)))

    def prior(self, n: int, rng: np.random.Generator, extra=None) -> np.ndarray:
        """``n`` draws of the uniform prior: ``sampler`` where given, else ``uniform_states`` over the
        extent."""
        return (
            self.sampler(n, rng) if self.sampler is not None else uniform_states(self.extent, n, rng, extra)
        )

    def predict(self, belief: MCLBelief, model, u, u_cov, rng: np.random.Generator) -> MCLBelief:
        """Move every particle by ``model`` with its own input sample (12.68b); weights unchanged."""
        p = belief.particles
        states = sample_motion(p.states, model, u, u_cov, rng)
        return MCLBelief(ParticleSet(states, p.log_weights), belief.w_slow, belief.w_fast, belief.updates)

    def update(self, belief: MCLBelief, log_likelihood, count: int = 1) -> tuple[MCLBelief, UpdateStats]:
        """Reweight by ``log_likelihood (P,)`` of ``count`` measurements (12.68b), normalize (12.69).

        The mean likelihood w = sum_i w_i p(z | x_i), per measurement (its count-th root), updates the
        averages w_a += max(alpha_a, 1 / n) (w - w_a) of the n-th update: the first updates average plainly
        (no start from a single, possibly tiny, value), later ones decay exponentially. A measurement
        impossible under every particle leaves the weights as they were.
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
        w = math.exp(min(max(per, -700.0), 700.0))
        n = belief.updates + 1
        w_slow = belief.w_slow + max(self.alpha_slow, 1.0 / n) * (w - belief.w_slow)
        w_fast = belief.w_fast + max(self.alpha_fast, 1.0 / n) * (w - belief.w_fast)
        out = ParticleSet(p.states, joint - total)
        return MCLBelief(out, w_slow, w_fast, n), UpdateStats(per, out.ess, count)

    def injection(self, belief: MCLBelief) -> float:
        """The fraction of uniform particles a resampling of ``belief`` injects (module docstring)."""
        if not self.alpha_fast or belief.updates < self.warmup or not belief.w_slow > 0.0:
            return 0.0
        return max(0.0, 1.0 - belief.w_fast / (self.inject_ratio * belief.w_slow))

    def resample(
        self, belief: MCLBelief, rng: np.random.Generator, extra=None, force: bool = False
    ) -> tuple[MCLBelief, bool]:
        """Resample when ESS < threshold * P (or ``force``): to the KLD size when enabled, with uniform
        particles injected in proportion max(0, 1 - w_fast / (inject_ratio w_slow)) once ``warmup``
        updates have been averaged. Returns the belief and whether it resampled."""
        p = belief.particles
        if not force and not p.ess < self.resample_threshold * p.size:
            return belief, False
        w = p.weights
        n = p.size
        if self.kld:
            n = kld_size(p.states, w, self.kld_bin, self.kld_epsilon, self.kld_delta, self.n_min, self.n_max)
        rate = self.injection(belief)
        inject = int(rng.binomial(n, rate)) if rate > 0.0 else 0
        idx = RESAMPLERS[self.method](w, rng, size=n - inject) if inject < n else np.empty(0, dtype=int)
        states = p.states[idx]
        if self.regularize and len(idx) > 1:
            states[:, :3] += kernel_jitter(belief.pose()[1], len(idx), rng)
            states[:, 2] = wrap(states[:, 2])
        if inject:
            states = np.concatenate([states, self.prior(inject, rng, extra)])
        out = ParticleSet(states, np.full(n, -math.log(n)))
        return MCLBelief(out, belief.w_slow, belief.w_fast, belief.updates), True


@dataclass(frozen=True)
class CalibratedUnicycle:
    """The unicycle driven by commands, with the command calibration as per-particle states.

    x = [x, y, theta, k_v, k_w, b_w, c_v, k_s, ...] [m, m, rad, -, -, rad/s, s/rad, -] as
    ``locmap.localization.calibration.STATE_LABELS``: speed scale k_v, speed lost per unit turn rate c_v,
    turn-rate scales k_w (moving) and k_s (in place), random walks, and a first-order Gauss-Markov turn-rate
    error b_w of correlation time ``bias_tau`` [s]; components after the eighth are carried unchanged. A step
    of the commanded increments [ds, dtheta] over dt moves the pose by ``locmap.models.motion.Unicycle`` with
    ds_a = (k_v - c_v |dtheta| / dt) ds and dtheta_a = k dtheta + b_w dt (k = k_w moving, k_s in place;
    b_w only while the robot is commanded to move or turn), the same model as the EKF's ``CalibratedStep``.
    Sampled per particle, the states follow errors that persist in time (the robots' turn-rate shortfall),
    which white input noise cannot describe.

    The slow noises (the scales' random walks and the pose diffusion) do not act at every step but through
    ``diffuse`` over longer intervals: their increments over a second are a few thousandths, far below the
    scales' spread, and drawing them at every 0.1 s step would cost more than the step itself.
    """

    bias_tau: float = 2.0
    base: Unicycle = Unicycle()

    def __post_init__(self):
        if not (math.isfinite(self.bias_tau) and self.bias_tau > 0):
            raise InputError(f"bias_tau must be positive, got {self.bias_tau!r}")

    def step(self, u, dt: float) -> CommandStep:
        """The motion model of one step: commanded increments ``u`` = [ds, dtheta] [m, rad] over ``dt`` [s].

        Whether the robot moves (|ds| > ``SPIN_SPEED`` dt) or turns (|dtheta| > ``STILL_RATE`` dt) is decided
        on the command, not on a particle's noisy sample of it."""
        u = np.asarray(u, dtype=float)
        if u.shape != (2,) or not dt >= 0.0:
            raise InputError(f"u must be (2,) and dt >= 0, got {u.shape} and {dt!r}")
        moving = bool(abs(u[0]) > SPIN_SPEED * dt)
        active = moving or bool(abs(u[1]) > STILL_RATE * dt)
        return CommandStep(float(dt), math.exp(-dt / self.bias_tau), moving, active, self.base)

    def diffuse(self, states, moving_dt: float, spinning_dt: float, scale_walk, pose_walk, rng) -> np.ndarray:
        """``states (P, >= 8)`` after the scales' random walks (densities ``scale_walk`` = (q_v for k_v and
        c_v, q_w for k_w and k_s) [1/sqrt(s)]) and the world-frame pose diffusion ``pose_walk`` = (q_xy
        [m/sqrt(s)], q_theta [rad/sqrt(s)]) over the time the robot was commanded to move, ``moving_dt``
        [s], and to turn in place, ``spinning_dt`` [s]. A scale walks only while it acts (k_v, k_w, c_v
        while moving, k_s while turning in place): a scale no reading can observe would otherwise spread
        without bound over the particles. A robot at rest does not drift. Returns a new array."""
        q_v, q_w = scale_walk
        q_p, q_t = pose_walk
        active = moving_dt + spinning_dt
        var = np.array(
            [q_p * q_p * active, q_p * q_p * active, q_t * q_t * active]
            + [
                q_v * q_v * moving_dt,
                q_w * q_w * moving_dt,
                0.0,
                q_v * q_v * moving_dt,
                q_w * q_w * spinning_dt,
            ]
        )
        out = np.array(states, dtype=float)
        out[:, :8] += rng.standard_normal((out.shape[0], 8)) * np.sqrt(var)
        out[:, 2] = wrap(out[:, 2])
        return out


@dataclass(frozen=True)
class CommandStep:
    """x' = f(x, u) of one step of ``CalibratedUnicycle`` for states ``(..., >= 8)``.

    u = [ds, dtheta, n_b]: the commanded increments (with a particle's input noise) and the innovation of
    the turn-rate error. ``moving`` and ``active`` come from the command (``CalibratedUnicycle.step``)."""

    dt: float
    decay: float
    moving: bool
    active: bool
    base: Unicycle

    def noise(self, u_cov, bias_std: float) -> np.ndarray:
        """The input covariance ``(3, 3)``: ``u_cov (2, 2)`` of the commanded increments and the
        Gauss-Markov innovation sigma_b^2 (1 - exp(-2 dt / tau)) of the turn-rate error."""
        U = np.zeros((3, 3))
        U[:2, :2] = u_cov
        U[2, 2] = bias_std**2 * (1.0 - self.decay * self.decay)
        return U

    def f(self, x, u) -> np.ndarray:
        """Next states ``(..., n)`` from states ``(..., n >= 8)`` and inputs ``(..., 3)``."""
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        if x.shape[-1] < 8 or u.shape[-1] != 3:
            raise InputError(f"x must be (..., >= 8) and u (..., 3), got {x.shape} and {u.shape}")
        ds, dth = u[..., 0], u[..., 1]
        turn = x[..., 4 if self.moving else 7] * dth
        if self.active:
            turn = turn + x[..., 5] * self.dt
        rate = np.abs(dth) / self.dt if self.dt > 0 else 0.0
        travel = (x[..., 3] - x[..., 6] * rate) * ds
        shape = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        out = np.array(np.broadcast_to(x, shape + x.shape[-1:]))
        out[..., :3] = self.base.f(x[..., :3], np.stack([travel, turn], axis=-1))
        out[..., 5] = x[..., 5] * self.decay + u[..., 2]
        return out


@dataclass(frozen=True)
class ReadingUpdate:
    """A Rao-Blackwellized range-bearing update (``calibrated_update``): the log marginal likelihood
    ``log_likelihood (P,)``, the particles' ``states`` with their updated calibration means, the shared
    calibration covariance ``cov (k, k)`` and each particle's probability that the reading is no outlier,
    ``inlier (P,)``."""

    log_likelihood: np.ndarray
    states: np.ndarray
    cov: np.ndarray
    inlier: np.ndarray


def calibrated_update(
    states, first: int, cov, landmark, row: int, z, R, log_weights, p_outlier: float = 0.0, density=1.0
) -> ReadingUpdate:
    """One range-bearing reading ``z`` = [r, b] [m, rad] of ``landmark`` (2,), its sensor calibration
    marginalized per particle (Rao-Blackwellized MCL).

    Given a particle's pose, the reading is linear in the calibration of
    ``locmap.localization.calibration.SensorCalibration``, theta = [s_r, d_r, o_r, b_b, c_r, e_1..e_M]:
    z = H theta + [0, b] + v, H = [[r, b^2 r, 1, 0, 1, 0.. 1 (e_row) ..], [0, 0, 0, 1, 0, ..]], v ~ N(0, R),
    with r, b the particle's true range and bearing. Each particle holds the mean of theta in
    ``states[:, first:first + k]``; they share the covariance ``cov (k, k)``. The weight is the marginal
    likelihood N(nu; 0, S_i), S_i = H_i C H_i^T + R, mixed with an outlier of probability ``p_outlier`` and
    ``density`` [1/(m rad)]; each mean takes the Kalman step m_i += gamma_i K_i nu_i (K_i = C H_i^T S_i^-1,
    gamma_i the inlier probability). The covariance becomes the particles' average posterior covariance,
    C - sum_i w_i gamma_i K_i S_i K_i^T with the posterior weights w_i: exact for particles of one pose,
    and it costs O(P k) rather than the O(P k^2) of a covariance per particle. ``log_weights (P,)`` are the
    prior log weights.
    """
    C = np.asarray(cov, dtype=float)
    k = C.shape[0]
    th = states[:, first : first + k]
    dx, dy = landmark[0] - states[:, 0], landmark[1] - states[:, 1]
    r = np.hypot(dx, dy)
    b = wrap(np.arctan2(dy, dx) - states[:, 2])
    # H restricted to the columns J it touches: the range row h (P, 6), the bearing row the unit vector e_3
    J = np.array([0, 1, 2, 3, 4, 5 + row])
    h = np.zeros((states.shape[0], 6))
    h[:, 0], h[:, 1], h[:, 2], h[:, 4], h[:, 5] = r, b * b * r, 1.0, 1.0, 1.0
    nu_r = z[0] - (th[:, 0] + th[:, 1] * b * b) * r - th[:, 2] - th[:, 4] - th[:, 5 + row]
    nu_b = wrap(z[1] - b - th[:, 3])
    CJ = C[J]  # (6, k)
    hC = h @ CJ[:, J]  # (P, 6)
    hC *= h
    s00 = hC.sum(axis=1) + R[0, 0]
    s01 = h @ CJ[3, J] + R[0, 1]
    s11 = C[3, 3] + R[1, 1]
    det = s00 * s11 - s01 * s01
    i00, i01, i11 = s11 / det, -s01 / det, s00 / det  # S^-1
    g_r, g_b = i00 * nu_r + i01 * nu_b, i01 * nu_r + i11 * nu_b  # S^-1 nu
    ll_in = -0.5 * (nu_r * g_r + nu_b * g_b + np.log(det)) - _LOG_2PI
    if p_outlier > 0.0:
        ll = np.logaddexp(ll_in + math.log1p(-p_outlier), math.log(p_outlier * density))
        gamma = np.exp(ll_in + math.log1p(-p_outlier) - ll)
    else:
        ll, gamma = ll_in, np.ones_like(ll_in)
    Ht_g = h * (gamma * g_r)[:, None]  # gamma H^T S^-1 nu on J
    Ht_g[:, 3] += gamma * g_b
    out = np.array(states)
    out[:, first : first + k] += Ht_g @ CJ
    post = log_weights + ll
    w = np.exp(post - logsumexp(post)) * gamma
    A = (h * (w * i00)[:, None]).T @ h  # sum_i w_i gamma_i H_i^T S_i^-1 H_i
    v = (w * i01) @ h
    A[3] += v
    A[:, 3] += v
    A[3, 3] += w @ i11
    C_new = C - CJ.T @ A @ CJ
    return ReadingUpdate(ll, out, 0.5 * (C_new + C_new.T), gamma)


def propagate_calibration(states, first: int, cov, sensor: SensorCalibration, dt: float):
    """The calibration of ``calibrated_update`` ``dt`` [s] later: the Gauss-Markov errors [b_b, c_r,
    e_1..e_M] (components 3 on) decay by a = exp(-dt / tau) in every particle's mean and in the shared
    covariance, which gains their innovation variances sigma^2 (1 - a^2). Returns (states, cov)."""
    C = np.array(cov, dtype=float)
    k = C.shape[0]
    a = sensor.decay(dt, k - 5)
    out = np.array(states)
    out[:, first + 3 : first + k] *= a
    C[3:, :] *= a[:, None]
    C[:, 3:] *= a[None, :]
    C[range(3, k), range(3, k)] += sensor.q(dt, k - 5)
    return out, C


def kernel_jitter(cov, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` pose offsets ``(n, 3)`` from N(0, h^2 cov): the Gaussian kernel of the regularized particle
    filter
    (Musso, Oudjane and Le Gland 2001) for the weighted pose covariance ``cov (3, 3)``, with the bandwidth
    that minimizes the mean integrated squared error for a Gaussian posterior,
    h = (4 / (d + 2))^(1 / (d + 4)) n^(-1 / (d + 4)), d = 3: 0.36 at n = 1000, 0.19 at n = 100000."""
    h = (4.0 / 5.0) ** (1.0 / 7.0) * n ** (-1.0 / 7.0)
    vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
    L = vecs * np.sqrt(np.clip(vals, 0.0, None))
    return h * rng.standard_normal((n, 3)) @ L.T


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


def reading_states(landmark, z, R, n: int, rng: np.random.Generator, extra=None) -> np.ndarray:
    """``n`` poses ``(n, 3 + n_extra)`` drawn from p(x | z) of one range-bearing reading ``z`` = [r, b]
    [m, rad] of ``landmark`` (2,) under a uniform prior: heading uniform in [-pi, pi), range and bearing
    from N(z, R), the position l - r [cos(theta + b), sin(theta + b)]. Global localization from the first
    reading: the particles cover the two-dimensional set of poses consistent with it, not the whole
    three-dimensional space. Components after the pose are uniform within ``extra`` rows (low, high).
    """
    if int(n) != n or n < 1:
        raise InputError(f"the particle count must be a positive integer, got {n!r}")
    lm = np.asarray(landmark, dtype=float)
    z = np.asarray(z, dtype=float)
    if lm.shape != (2,) or z.shape != (2,):
        raise InputError(f"landmark and z must have shape (2,), got {lm.shape} and {z.shape}")
    L = np.linalg.cholesky(as_covariance(R, "R", 2))
    rb = z + rng.standard_normal((int(n), 2)) @ L.T
    theta = rng.uniform(-math.pi, math.pi, int(n))
    a = theta + rb[:, 1]
    pose = np.column_stack([lm[0] - rb[:, 0] * np.cos(a), lm[1] - rb[:, 0] * np.sin(a), theta])
    if extra is None:
        return pose
    e = as_matrix(extra, "extra", (None, 2))
    return np.column_stack([pose, rng.uniform(e[:, 0], e[:, 1], (int(n), e.shape[0]))])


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
    const = np.sum(np.log(np.diag(L))) + 0.5 * k * _LOG_2PI
    diagonal = not np.count_nonzero(L - np.diag(np.diag(L)))
    if diagonal and isinstance(sensor, RangeBearing):
        ll = _range_bearing_ll(sensor.sensor_pose(states[:, :3]), lm, z, np.diag(L)) - const
    else:
        nu = sensor.residual(z, sensor.h(states[:, None, :3], lm))  # (P, M, k)
        white = nu / np.diag(L) if diagonal else np.linalg.solve(L, nu[..., None])[..., 0]
        ll = -0.5 * np.einsum("pmk,pmk->pm", white, white) - const
    if p_outlier > 0.0:
        ll = np.logaddexp(ll + math.log1p(-p_outlier), math.log(p_outlier * outlier_density))
    return ll.sum(axis=1)


def _range_bearing_ll(pose, lm, z, sigma) -> np.ndarray:
    """-0.5 |whitened residual|^2 ``(P, M)`` of range-bearing readings ``z (M, 2)`` of ``lm (M, 2)`` from
    sensor poses ``(P, 3)`` with independent noises ``sigma`` = (sigma_r, sigma_b): the same as the
    sensor's h and residual, written out on (P, M) arrays without the (P, M, 2) intermediates."""
    dx = lm[:, 0] - pose[:, 0, None]
    dy = lm[:, 1] - pose[:, 1, None]
    b = np.arctan2(dy, dx)
    dx *= dx
    dy *= dy
    dx += dy
    r = np.sqrt(dx, out=dx)
    r -= z[:, 0]
    r *= 1.0 / sigma[0]
    b -= pose[:, 2, None]
    b -= z[:, 1]
    np.abs(b, out=b)
    np.remainder(b, 2.0 * math.pi, out=b)
    np.minimum(b, 2.0 * math.pi - b, out=b)  # |wrapped bearing residual|: only its square counts
    b *= 1.0 / sigma[1]
    r *= r
    b *= b
    r += b
    r *= -0.5
    return r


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
