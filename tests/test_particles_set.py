"""ParticleSet: effective sample size (12.70), log-weight reweighting (12.68b)-(12.69), weighted moments with
headings averaged on the circle."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import softmax

from locmap.errors import InputError
from locmap.estimation.particles import ParticleSet


def test_ess_is_p_for_uniform_and_one_for_degenerate():
    states = np.zeros((50, 2))
    assert ParticleSet.uniform(states).ess == pytest.approx(50.0, rel=1e-12)
    lw = np.full(50, -np.inf)
    lw[17] = 3.0
    assert ParticleSet(states, lw).ess == pytest.approx(1.0, rel=1e-12)
    # weights (0.5, 0.25, 0.25): 1 / (0.25 + 0.0625 + 0.0625) = 8/3
    assert ParticleSet(states[:3], np.log([2.0, 1.0, 1.0])).ess == pytest.approx(8.0 / 3.0, rel=1e-12)


def test_weights_survive_extreme_log_likelihoods():
    rng = np.random.default_rng(3)
    pset = ParticleSet.uniform(rng.normal(size=(6, 2)))
    ll = np.array([-1.0e5, -1.0e5 - 1.0, -2.0e5, -np.inf, -1.0e5 - 0.5, -3.0e5])
    out = pset.reweight(ll)
    assert np.all(np.isfinite(out.weights))
    assert np.allclose(out.weights, softmax(np.where(np.isinf(ll), -1e300, ll)), rtol=1e-12, atol=1e-300)
    assert out.weights[3] == 0.0
    # large positive log-likelihoods, repeated many times: the log-weights stay normalized
    for _ in range(100):
        out = out.reweight(np.array([800.0, 801.0, 0.0, 0.0, 799.0, 0.0]))
    assert np.all(np.isfinite(out.log_weights[[0, 1, 4]]))
    assert out.weights.sum() == pytest.approx(1.0)
    assert out.weights[1] == pytest.approx(1.0)


def test_reweight_is_bayes_rule_on_the_weights():
    """Posterior weights proportional to prior weight times likelihood, computed directly."""
    rng = np.random.default_rng(4)
    prior = rng.random(20)
    like = rng.random(20)
    pset = ParticleSet(rng.normal(size=(20, 3)), np.log(prior))
    post = pset.reweight(np.log(like))
    assert np.allclose(post.weights, prior * like / np.sum(prior * like), rtol=1e-12)
    assert np.array_equal(post.states, pset.states)


def test_reweight_to_zero_everywhere_raises():
    pset = ParticleSet(np.zeros((3, 1)), np.array([0.0, -np.inf, 0.0]))
    with pytest.raises(InputError, match="zero likelihood"):
        pset.reweight(np.array([-np.inf, 0.0, -np.inf]))


def test_weighted_mean_and_cov_equal_numpy():
    rng = np.random.default_rng(5)
    states = rng.normal(size=(200, 3)) * [1.0, 2.0, 0.5] + [4.0, -1.0, 0.2]
    w = rng.random(200)
    pset = ParticleSet(states, np.log(w))
    assert np.allclose(pset.mean(), np.average(states, axis=0, weights=w), rtol=1e-12)
    assert np.allclose(pset.cov(), np.cov(states.T, aweights=w, bias=True), rtol=1e-10, atol=1e-14)


def test_circular_mean_across_the_seam():
    """Headings pi - 0.1 (weight 3/4) and -pi + 0.1 (weight 1/4): the resultant vector is
    (-cos 0.1, 0.5 sin 0.1), so the mean is pi - atan(0.5 tan 0.1), not the arithmetic pi/2 - 0.05."""
    states = np.array([[1.0, np.pi - 0.1], [3.0, -np.pi + 0.1]])
    pset = ParticleSet(states, np.log([0.75, 0.25]))
    mean = pset.mean(angle_dims=[1])
    assert mean[0] == pytest.approx(1.5)
    assert mean[1] == pytest.approx(np.pi - np.arctan(0.5 * np.tan(0.1)), abs=1e-12)
    # equal weights: exactly on the seam, wrapped to [-pi, pi)
    even = ParticleSet.uniform(states).mean(angle_dims=1)
    assert even[1] == pytest.approx(-np.pi, abs=1e-12)


def test_circular_cov_across_the_seam_equals_the_unwrapped_cov():
    rng = np.random.default_rng(6)
    heading = np.pi + 0.2 * rng.normal(size=300)  # around pi, crossing the seam
    states = np.column_stack([rng.normal(size=300), (heading + np.pi) % (2 * np.pi) - np.pi])
    w = rng.random(300)
    pset = ParticleSet(states, np.log(w))
    unwrapped = np.column_stack([states[:, 0], heading])
    assert np.allclose(
        pset.cov(angle_dims=[1]), np.cov(unwrapped.T, aweights=w, bias=True), rtol=0, atol=1e-13
    )
    assert pset.cov()[1, 1] > 5.0  # naive: the cloud looks spread over the whole circle


@pytest.mark.parametrize(
    "states, log_weights, match",
    [
        (np.zeros(3), np.zeros(3), "states"),
        (np.zeros((3, 2)), np.zeros(2), "log_weights"),
        (np.zeros((2, 2)), np.array([np.nan, 0.0]), "NaN"),
        (np.zeros((2, 2)), np.array([-np.inf, -np.inf]), "-inf everywhere"),
    ],
)
def test_bad_particle_sets_raise(states, log_weights, match):
    with pytest.raises(InputError, match=match):
        ParticleSet(states, log_weights)


def test_bad_angle_dims_and_likelihood_shapes_raise():
    pset = ParticleSet.uniform(np.zeros((4, 2)))
    with pytest.raises(InputError, match="angle_dims"):
        pset.mean(angle_dims=[2])
    with pytest.raises(InputError, match="log_likelihood"):
        pset.reweight(np.zeros(3))
