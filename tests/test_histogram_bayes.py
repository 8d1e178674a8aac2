"""The Bayes updating rule (12.15b) against hand-computed examples."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation.histogram import bayes_update


def test_door_example():
    """Is the door open? Prior 1/2; the sensor reports 'open' with P = 0.6 if open, 0.3 if closed.
    P(open | z) = 0.6 * 0.5 / (0.6 * 0.5 + 0.3 * 0.5) = 2/3; a second 'open' reading gives
    0.6 * 2/3 / (0.6 * 2/3 + 0.3 * 1/3) = 0.8."""
    once = bayes_update([0.5, 0.5], [0.6, 0.3])
    assert once == pytest.approx([2.0 / 3.0, 1.0 / 3.0], abs=1e-15)
    twice = bayes_update(once, [0.6, 0.3])
    assert twice == pytest.approx([0.8, 0.2], abs=1e-15)


def test_order_of_evidence_does_not_matter():
    """(12.15b) applied to e1 then e2 equals e2 then e1 equals the joint likelihood at once."""
    rng = np.random.default_rng(0)
    prior, e1, e2 = rng.random(7), rng.random(7), rng.random(7)
    a = bayes_update(bayes_update(prior, e1), e2)
    b = bayes_update(bayes_update(prior, e2), e1)
    c = bayes_update(prior, e1 * e2)
    assert np.allclose(a, b, rtol=1e-13) and np.allclose(a, c, rtol=1e-13)
    assert np.allclose(c, prior * e1 * e2 / np.sum(prior * e1 * e2), rtol=1e-13)


def test_tiny_likelihoods_do_not_underflow():
    """Likelihoods of 1e-300 times a prior of 1e-20 underflow when multiplied directly."""
    post = bayes_update([1e-20, 1e-20, 2e-20], [1e-300, 3e-300, 0.0])
    assert post == pytest.approx([0.25, 0.75, 0.0], abs=1e-14)


def test_grid_shaped_hypotheses():
    prior = np.full((2, 3), 1.0 / 6.0)
    like = np.array([[1.0, 0.0, 1.0], [2.0, 0.0, 0.0]])
    assert np.allclose(bayes_update(prior, like), like / 4.0)


def test_zero_evidence_raises():
    with pytest.raises(InputError, match="zero probability"):
        bayes_update([0.5, 0.5, 0.0], [0.0, 0.0, 0.9])


@pytest.mark.parametrize(
    "prior, like, match",
    [
        ([0.5, 0.5], [0.5, 0.2, 0.3], "likelihood must have shape"),
        ([0.5, -0.5], [0.5, 0.2], "prior must be finite and non-negative"),
        ([0.5, 0.5], [np.nan, 0.2], "likelihood must be finite"),
    ],
)
def test_bad_inputs_raise(prior, like, match):
    with pytest.raises(InputError, match=match):
        bayes_update(prior, like)
