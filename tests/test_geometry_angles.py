"""Angle wrapping, differences and circular statistics, against closed forms and scipy.stats."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import circmean, circstd

from locmap.errors import InputError
from locmap.geometry.angles import angle_diff, circular_mean, circular_std, wrap

finite = st.floats(-1e6, 1e6, allow_nan=False)


@given(finite)
def test_wrap_lands_in_half_open_range_and_differs_by_whole_turns(a):
    w = float(wrap(a))
    assert -np.pi <= w < np.pi
    turns = (a - w) / (2 * np.pi)
    assert abs(turns - round(turns)) < 1e-9 * max(1.0, abs(turns))


def test_wrap_at_the_edges():
    below_minus_pi = np.nextafter(-np.pi, -4.0)  # the float remainder rounds this one up to 2 pi
    edges = np.array([np.pi, -np.pi, 3 * np.pi, -3 * np.pi, below_minus_pi, np.nextafter(np.pi, 0.0)])
    w = wrap(edges)
    assert np.all(w < np.pi) and np.all(w >= -np.pi)
    np.testing.assert_allclose(w[:4], -np.pi)
    # the last two sit within a rounding error of the seam: on the circle they stay where they were
    np.testing.assert_allclose(np.exp(1j * w[4:]), np.exp(1j * edges[4:]), rtol=0, atol=1e-15)


@given(finite, finite)
def test_angle_diff_is_the_shortest_signed_rotation(a, b):
    d = float(angle_diff(a, b))
    assert -np.pi <= d < np.pi
    np.testing.assert_allclose([np.cos(d), np.sin(d)], [np.cos(a - b), np.sin(a - b)], atol=1e-9)


def test_circular_mean_across_the_seam():
    a = np.array([np.pi - 0.1, -np.pi + 0.1, np.pi - 0.05, -np.pi + 0.05])
    assert abs(abs(float(circular_mean(a))) - np.pi) < 1e-12  # the arithmetic mean would say 0
    np.testing.assert_allclose(circular_mean([3.1, -3.0]), wrap(0.5 * (3.1 - 3.0 + 2 * np.pi)), atol=1e-12)


def test_circular_statistics_equal_scipy_along_an_axis():
    rng = np.random.default_rng(1)
    a = wrap(rng.vonmises(2.8, 3.0, size=(5, 200)))
    np.testing.assert_allclose(circular_mean(a, axis=1), wrap(circmean(a, np.pi, -np.pi, axis=1)), atol=1e-12)
    np.testing.assert_allclose(circular_std(a, axis=1), circstd(a, np.pi, -np.pi, axis=1), rtol=1e-12)
    np.testing.assert_allclose(circular_std(a), circstd(a, np.pi, -np.pi), rtol=1e-12)


def test_integer_weights_equal_repeated_samples():
    a = np.array([0.3, -2.9, 3.0, 1.0])
    w = np.array([3, 1, 2, 0])
    repeated = np.repeat(a, w)
    np.testing.assert_allclose(circular_mean(a, w), circular_mean(repeated), atol=1e-14)
    np.testing.assert_allclose(circular_std(a, w), circular_std(repeated), rtol=1e-12)


def test_circular_std_approaches_the_linear_std_for_concentrated_angles():
    rng = np.random.default_rng(2)
    a = wrap(np.pi + 0.01 * rng.standard_normal(5000))  # straddles the seam
    assert abs(float(circular_std(a)) / 0.01 - 1.0) < 0.05
    assert float(circular_std([0.0, np.pi / 2, np.pi, -np.pi / 2])) > 8.0  # R = 0 up to rounding
    assert float(circular_std([0.0, np.pi], weights=[1.0, 1.0])) > 8.0


def test_bad_inputs_raise_input_error():
    with pytest.raises(InputError, match="weights"):
        circular_mean([0.0, 1.0], weights=[1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="non-negative"):
        circular_mean([0.0, 1.0], weights=[1.0, -2.0])
    with pytest.raises(InputError, match="zero"):
        circular_std([0.0, 1.0], weights=[0.0, 0.0])
    with pytest.raises(InputError, match="axis"):
        circular_mean(np.zeros((2, 3)), axis=2)
    with pytest.raises(InputError, match="empty"):
        circular_mean([])
