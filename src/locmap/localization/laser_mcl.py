"""Monte Carlo localization of a planar laser on an occupancy grid map.

The particle filter is ``localization.particle.MCL`` (KLD-sized resampling, augmented MCL's injection for
kidnapping, regularized resampling); this module gives it what a grid map and a laser need:

- the motion model of odometry increments u = (dx, dy, dtheta) in the previous pose's frame, sampled as
  Thrun, Burgard and Fox's ``sample_motion_model_odometry`` (*Probabilistic Robotics*, Table 5.6): u as a
  rotation rot1, a translation trans and a rotation rot2, each perturbed with the variance alpha1 rot^2 +
  alpha2 trans^2 (rotations) or alpha3 trans^2 + alpha4 (rot1^2 + rot2^2) (translation); a backward
  increment (dx < 0) is a negative translation;
- the likelihood-field beam model (``mapping.occupancy_fields.LikelihoodField``) on every ``beam_step``-th
  beam, its log-likelihood multiplied by ``beam_weight`` (< 1: the beams are not independent, Thrun 6.4);
  with several fields of growing hit noise sigma, the one used is the widest whose sigma does not exceed
  ``spread`` times the cloud's position spread (sqrt of the mean of the x and y variances), and the
  sharpest when none does: a spread-out cloud (a global start) sees wide basins it can fall into instead of
  needles no particle hits, a converged one the sharp field;
- a uniform prior over the map's free cells (``FreeSpace``), for the global start and the injections;
- progressive correction (Oudjane and Musso 2000) where the likelihood is too sharp for the particle set
  (a global start, or a prediction much wider than the scan's posterior): the weight p(z | x)^lambda is
  applied in stages, each lambda the largest keeping the effective sample size at ``ess_target`` P, the set
  resampled and jittered (``jitter``) between stages, until the exponents sum to one. The averages of
  augmented MCL see the scan's full likelihood under the predicted set, as without the stages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..estimation.particles import ParticleSet, systematic
from ..geometry.angles import wrap
from ..mapping.occupancy import OccupancyGrid
from ..mapping.occupancy_fields import LikelihoodField
from .particle import MCL, MCLBelief, UpdateStats

__all__ = ["FreeSpace", "LaserMCL", "LaserStep", "sample_odometry"]


def sample_odometry(states, u, alphas, rng: np.random.Generator) -> np.ndarray:
    """Poses (P, 3) moved by the odometry increment ``u`` (3,) with the noise of ``alphas`` (a1..a4), each
    particle its own draw (module docstring; Table 5.6)."""
    states = np.asarray(states, dtype=float)
    dx, dy, dth = (float(v) for v in u)
    a1, a2, a3, a4 = (float(a) for a in alphas)
    trans = math.hypot(dx, dy)
    backward = dx < 0.0
    rot1 = math.atan2(-dy, -dx) if backward else math.atan2(dy, dx)
    if trans < 1e-6:
        rot1 = 0.0
    rot2 = float(wrap(dth - rot1))
    n = len(states)
    s_rot1 = math.sqrt(a1 * rot1**2 + a2 * trans**2)
    s_trans = math.sqrt(a3 * trans**2 + a4 * (rot1**2 + rot2**2))
    s_rot2 = math.sqrt(a1 * rot2**2 + a2 * trans**2)
    r1 = rot1 + s_rot1 * rng.standard_normal(n)
    tr = (-trans if backward else trans) + s_trans * rng.standard_normal(n)
    r2 = rot2 + s_rot2 * rng.standard_normal(n)
    heading = states[:, 2] + r1
    out = states.copy()
    out[:, 0] += tr * np.cos(heading)
    out[:, 1] += tr * np.sin(heading)
    out[:, 2] = wrap(heading + r2)
    return out


@dataclass(frozen=True)
class FreeSpace:
    """Poses uniform over a grid's free cells (p < ``threshold``) and all headings: a callable sampler
    ``(n, rng) -> (n, 3)`` for ``MCL.sampler``."""

    grid: OccupancyGrid
    threshold: float = 0.196

    def __post_init__(self):
        cells = np.argwhere(self.grid.free(self.threshold))
        if len(cells) == 0:
            raise InputError(f"the map has no free cell (p < {self.threshold})")
        object.__setattr__(self, "cells", cells)

    def __call__(self, n: int, rng: np.random.Generator) -> np.ndarray:
        pick = self.cells[rng.integers(0, len(self.cells), int(n))]
        xy = self.grid.origin + (pick[:, ::-1] + rng.random((int(n), 2))) * self.grid.resolution
        return np.column_stack([xy, rng.uniform(-math.pi, math.pi, int(n))])

    @property
    def area(self) -> float:
        """The free area [m^2]."""
        return len(self.cells) * self.grid.resolution**2


@dataclass(frozen=True)
class LaserStep:
    """What one scan did: the update's statistics, the particle count after resampling, whether it
    resampled, the fraction of uniform particles the resampling injected and the progressive-correction
    stages (1: the plain update)."""

    update: UpdateStats
    particles: int
    resampled: bool
    injection: float
    stages: int = 1


@dataclass(frozen=True)
class LaserMCL:
    """MCL on likelihood ``fields`` (sharpest first) with the odometry noise ``alphas`` (a1..a4), the filter
    ``mcl`` (its ``sampler`` a ``FreeSpace``), scored on every ``beam_step``-th beam with weight
    ``beam_weight`` (module docstring)."""

    fields: tuple[LikelihoodField, ...]
    mcl: MCL
    alphas: tuple[float, float, float, float] = (0.05, 0.01, 0.05, 0.01)
    beam_step: int = 4
    beam_weight: float = 1.0
    min_range: float = 0.0
    ess_target: float = 0.3
    jitter: tuple[float, float, float] = (0.02, 0.02, 0.005)
    max_stages: int = 30
    spread: float = 0.1

    def field(self, states, log_weights) -> LikelihoodField:
        """The field for a cloud (module docstring)."""
        w = np.exp(log_weights - np.logaddexp.reduce(log_weights))
        xy = states[:, :2] - w @ states[:, :2]
        width = self.spread * math.sqrt(0.5 * float(w @ np.sum(xy**2, axis=1)))
        fitting = [f for f in self.fields if f.sigma <= width]
        return fitting[-1] if fitting else self.fields[0]

    def start(self, n: int, rng: np.random.Generator) -> MCLBelief:
        """Global localization: ``n`` particles from the uniform prior."""
        return self.mcl.uniform(n, rng)

    def step(
        self, belief: MCLBelief, u, ranges, angles, rng: np.random.Generator
    ) -> tuple[MCLBelief, LaserStep]:
        """Predict with the increment ``u`` (3,), weight by the scan ``ranges`` (B,) at ``angles`` (B,)
        (the sensor's pose is the particle's), resample as ``mcl`` decides."""
        p = belief.particles
        moved = sample_odometry(p.states, u, self.alphas, rng)
        belief = MCLBelief(type(p)(moved, p.log_weights), belief.w_slow, belief.w_fast, belief.updates)
        r = np.asarray(ranges, dtype=float)[:: self.beam_step]
        a = np.asarray(angles, dtype=float)[:: self.beam_step]
        field = self.field(moved, p.log_weights)
        ll = self.beam_weight * field.log_likelihood(moved, r, a, self.min_range)
        count = max(int(np.count_nonzero(np.isfinite(r) & (r < field.max_range))), 1)
        updated, stats = self.mcl.update(belief, ll, count)
        stages = 1
        if updated.particles.ess < self.ess_target * p.size and np.isfinite(stats.log_likelihood):
            staged, stages = self._progressive(field, moved, p.log_weights, ll, r, a, rng)
            updated = MCLBelief(staged, updated.w_slow, updated.w_fast, updated.updates)
        rate = self.mcl.injection(updated)
        belief, resampled = self.mcl.resample(updated, rng)
        return belief, LaserStep(stats, belief.particles.size, resampled, rate if resampled else 0.0, stages)

    def _progressive(self, field, states, log_weights, ll, r, a, rng) -> tuple[ParticleSet, int]:
        """The set weighted by p(z | x) in stages (module docstring) and the number of stages."""
        left, lw, stage = 1.0, np.asarray(log_weights, dtype=float), 0
        while True:
            stage += 1
            lam = left if stage == self.max_stages else _exponent(lw, ll, left, self.ess_target * len(lw))
            lw, left = lw + lam * ll, left - lam
            if left <= 1e-9:  # the last stage (max_stages at most) takes what is left
                return ParticleSet(states, lw - np.logaddexp.reduce(lw)), stage
            w = np.exp(lw - np.logaddexp.reduce(lw))
            states = states[systematic(w, rng)] + rng.standard_normal(states.shape) * np.asarray(self.jitter)
            states[:, 2] = wrap(states[:, 2])
            lw = np.full(len(states), -math.log(len(states)))
            ll = self.beam_weight * field.log_likelihood(states, r, a, self.min_range)


def _exponent(lw, ll, most: float, target: float) -> float:
    """The largest lambda in (0, most] whose weights lw + lambda ll keep an ESS of at least ``target``
    (bisection; ESS falls as lambda grows)."""

    def ess(lam):
        x = lw + lam * ll
        w = np.exp(x - x.max())
        return w.sum() ** 2 / (w @ w)

    if ess(most) >= target:
        return most
    lo, hi = 0.0, most
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ess(mid) >= target else (lo, mid)
    return max(lo, 1e-6 * most)
