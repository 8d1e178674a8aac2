"""Resamplers: unbiased offspring counts, lower variance for systematic and stratified, residual's fixed
copies, equality with filterpy given the same uniforms, and the ESS-triggered resample."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from conftest import reference
from locmap.errors import InputError
from locmap.estimation.particles import (
    ParticleSet,
    multinomial,
    resample,
    residual,
    stratified,
    systematic,
)

RESAMPLERS = [multinomial, stratified, systematic, residual]

# Uneven weights with a zero, an exact integer share (P w = 2) and tiny ones; P = 8.
WEIGHTS = np.array([0.31, 0.0, 0.25, 0.02, 0.17, 0.005, 0.125, 0.12])
WEIGHTS = WEIGHTS / WEIGHTS.sum()
P = WEIGHTS.size
DRAWS = 4000
# Family-wise false-alarm rate of the unbiasedness z-tests: 1e-3 over all resamplers and particles
# (Bonferroni), two-sided.
ALPHA = 1e-3
Z_CRIT = norm.ppf(1.0 - ALPHA / (2 * P * len(RESAMPLERS)))


def _counts(resampler, weights, draws, seed, size=None):
    """Offspring counts (draws, P) of ``draws`` independent resamplings."""
    rng = np.random.default_rng(seed)
    m = weights.size if size is None else size
    out = np.empty((draws, weights.size), dtype=int)
    for k in range(draws):
        idx = resampler(weights, rng, size)
        assert idx.shape == (m,)
        out[k] = np.bincount(idx, minlength=weights.size)
    return out


def _biased(counts, expected) -> bool:
    """z-test per particle of mean count against its expectation; exact check where the count never varies."""
    mean = counts.mean(axis=0)
    sd = counts.std(axis=0, ddof=1)
    fixed = sd == 0
    if np.any(mean[fixed] != expected[fixed]):
        return True
    z = (mean[~fixed] - expected[~fixed]) / (sd[~fixed] / np.sqrt(counts.shape[0]))
    return bool(np.any(np.abs(z) > Z_CRIT))


@pytest.mark.parametrize("resampler", RESAMPLERS, ids=lambda f: f.__name__)
def test_offspring_counts_are_unbiased(resampler):
    counts = _counts(resampler, WEIGHTS, DRAWS, seed=11)
    assert np.all(counts.sum(axis=1) == P)
    assert np.all(counts[:, 1] == 0)  # a zero-weight particle is never drawn
    assert not _biased(counts, P * WEIGHTS)


@pytest.mark.parametrize("resampler", RESAMPLERS, ids=lambda f: f.__name__)
def test_offspring_counts_are_unbiased_for_more_draws_than_particles(resampler):
    counts = _counts(resampler, WEIGHTS, 1500, seed=12, size=37)
    assert np.all(counts.sum(axis=1) == 37)
    assert not _biased(counts, 37 * WEIGHTS)


def test_the_unbiasedness_test_detects_a_biased_resampler():
    """The same z-test rejects multinomial resampling from the squared weights (a biased scheme)."""
    sharpened = lambda w, rng, size: multinomial(w**2, rng, size)
    counts = _counts(sharpened, WEIGHTS, DRAWS, seed=11)
    assert _biased(counts, P * WEIGHTS)


def test_systematic_and_stratified_have_lower_variance_than_multinomial():
    """Total offspring-count variance. Multinomial's is sum P w (1 - w) in closed form; systematic's is at
    most sum f (1 - f) with f the fractional part of P w. With 4000 draws the relative standard error of each
    variance estimate is about 2 %, far below the margins asserted (false-alarm rate well under 1e-6)."""
    var = {f.__name__: _counts(f, WEIGHTS, DRAWS, seed=13).var(axis=0, ddof=1).sum() for f in RESAMPLERS}
    closed = np.sum(P * WEIGHTS * (1.0 - WEIGHTS))
    assert var["multinomial"] == pytest.approx(closed, rel=0.1)
    frac = P * WEIGHTS - np.floor(P * WEIGHTS)
    assert var["systematic"] <= np.sum(frac * (1.0 - frac)) * 1.1
    assert var["systematic"] < 0.5 * var["multinomial"]
    assert var["stratified"] < 0.5 * var["multinomial"]
    assert var["residual"] < 0.5 * var["multinomial"]


def test_systematic_gives_floor_or_ceil_copies():
    counts = _counts(systematic, WEIGHTS, 500, seed=14)
    assert np.all(counts >= np.floor(P * WEIGHTS - 1e-12))
    assert np.all(counts <= np.ceil(P * WEIGHTS + 1e-12))


def test_residual_keeps_the_integer_part_deterministically():
    counts = _counts(residual, WEIGHTS, 500, seed=15)
    assert np.all(counts >= np.floor(P * WEIGHTS))
    # With every P w_i an integer nothing is left to chance.
    exact = np.array([0.5, 0.25, 0.25, 0.0])
    for seed in range(5):
        idx = residual(exact, np.random.default_rng(seed))
        assert np.array_equal(np.bincount(idx, minlength=4), [2, 1, 1, 0])


@pytest.mark.parametrize("name", ["systematic", "stratified"])
def test_equal_to_filterpy_given_the_same_uniforms(name, monkeypatch):
    """filterpy draws from numpy's global ``random``; feed it the uniforms our Generator draws."""
    reference("filterpy")
    import filterpy.monte_carlo.resampling as fp

    ours = {"systematic": systematic, "stratified": stratified}[name]
    theirs = getattr(fp, f"{name}_resample")
    w = np.random.default_rng(21).random(500) ** 3
    w /= w.sum()
    for seed in range(5):
        draw = np.random.default_rng(seed)
        uniforms = draw.random() if name == "systematic" else draw.random(w.size)
        monkeypatch.setattr(fp, "random", lambda *args, _u=uniforms: _u)
        assert np.array_equal(ours(w, np.random.default_rng(seed)), theirs(w))


@pytest.mark.parametrize("resampler", RESAMPLERS, ids=lambda f: f.__name__)
def test_zero_weights_at_the_ends_are_never_drawn(resampler):
    w = np.array([0.0, 0.0, 1.0 / 3.0, 0.0, 2.0 / 3.0, 0.0, 0.0])
    rng = np.random.default_rng(7)
    for _ in range(300):
        idx = resampler(w, rng)
        assert idx.shape == (7,) and set(idx) <= {2, 4}


def test_unnormalized_weights_are_accepted():
    a = systematic(3.0 * WEIGHTS, np.random.default_rng(1))
    b = systematic(WEIGHTS, np.random.default_rng(1))
    assert np.array_equal(a, b)


@pytest.mark.parametrize(
    "weights", [np.array([0.5, -0.1, 0.6]), np.array([0.0, 0.0]), np.array([np.nan, 1.0]), np.ones((2, 2))]
)
def test_bad_weights_raise(weights):
    with pytest.raises(InputError, match="weights"):
        systematic(weights, np.random.default_rng(0))


def _two_level_set(ess_target_heavy: int, p: int = 10) -> ParticleSet:
    """P particles, ``heavy`` of them with equal weight and the rest with zero: ESS = heavy exactly."""
    lw = np.full(p, -np.inf)
    lw[:ess_target_heavy] = 0.0
    return ParticleSet(np.arange(p, dtype=float)[:, None], lw)


def test_resample_fires_only_below_the_threshold():
    pset = _two_level_set(4)
    assert pset.ess == pytest.approx(4.0)
    same, fired = resample(pset, np.random.default_rng(0), threshold=0.3)  # 4 >= 3
    assert not fired and same is pset
    same, fired = resample(pset, np.random.default_rng(0), threshold=0.4)  # 4 >= 4: not below
    assert not fired and same is pset
    new, fired = resample(pset, np.random.default_rng(0), threshold=0.5)  # 4 < 5
    assert fired
    assert np.allclose(new.weights, 0.1)
    assert new.ess == pytest.approx(10.0)
    assert set(new.states[:, 0]) <= {0.0, 1.0, 2.0, 3.0}
    # systematic: each of the 4 heavy particles gets 10/4 -> 2 or 3 copies
    counts = np.bincount(new.states[:, 0].astype(int), minlength=10)
    assert np.all((counts[:4] == 2) | (counts[:4] == 3)) and counts.sum() == 10


@pytest.mark.parametrize("method", ["multinomial", "stratified", "systematic", "residual"])
def test_resample_methods_draw_only_live_particles(method):
    new, fired = resample(_two_level_set(3), np.random.default_rng(5), method=method)
    assert fired and set(new.states[:, 0]) <= {0.0, 1.0, 2.0}


def test_resample_rejects_bad_options():
    pset = _two_level_set(4)
    with pytest.raises(InputError, match="method"):
        resample(pset, np.random.default_rng(0), method="roulette")
    with pytest.raises(InputError, match="threshold"):
        resample(pset, np.random.default_rng(0), threshold=1.5)
