"""Fusion: (12.31) against the centralized update, naive fusion against covariance intersection."""

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation import fusion, kalman
from locmap.estimation.gaussian import Gaussian
from locmap.evaluation.consistency import chi2_interval


def _spd(rng, n, scale=1.0):
    A = rng.standard_normal((n, n))
    return scale * (A @ A.T + n * np.eye(n))


@pytest.mark.parametrize("seed", range(5))
def test_decentralized_equals_centralized_on_linear_systems(seed):
    rng = np.random.default_rng(seed)
    n = 4
    prior = Gaussian(rng.standard_normal(n), _spd(rng, n))
    zs, Hs, Rs = [], [], []
    for k in (1, 2, 3):
        Hs.append(rng.standard_normal((k, n)))
        Rs.append(_spd(rng, k, 0.1))
        zs.append(rng.standard_normal(k))
    central, info = fusion.centralized(prior, zs, Hs, Rs)
    local = [kalman.update(prior, z, H, R)[0] for z, H, R in zip(zs, Hs, Rs, strict=True)]
    fused = fusion.decentralized(prior, local)
    assert np.allclose(fused.mean, central.mean, atol=1e-10, rtol=0)
    assert np.allclose(fused.cov, central.cov, atol=1e-10, rtol=0)
    assert info.S.shape == (6, 6)
    # the naive sum counts the prior three times: too small a covariance
    naive = fusion.independent(local)
    assert np.all(np.linalg.eigvalsh(central.cov - naive.cov) > 1e-9)


def test_decentralized_wraps_angles_across_the_seam():
    prior = Gaussian(np.array([0.0, np.pi - 0.05]), np.diag([1.0, 0.04]))
    H, R = np.eye(2), np.diag([0.5, 0.02])
    # two local processors, each saw a heading just past the seam; work on unwrapped values as reference
    z1, z2 = np.array([0.1, -np.pi + 0.02]), np.array([-0.1, -np.pi + 0.04])
    unwrapped = Gaussian(prior.mean, prior.cov)
    l1 = kalman.update(unwrapped, z1 + [0, 2 * np.pi], H, R)[0]
    l2 = kalman.update(unwrapped, z2 + [0, 2 * np.pi], H, R)[0]
    ref = fusion.decentralized(prior, [l1, l2])
    wrapped = [Gaussian(np.array([g.mean[0], g.mean[1] - 2 * np.pi]), g.cov) for g in (l1, l2)]
    fused = fusion.decentralized(prior, wrapped, angle_dims=[1])
    expect = ref.mean[1] - 2 * np.pi if ref.mean[1] >= np.pi else ref.mean[1]
    assert fused.mean[1] == pytest.approx(expect, abs=1e-12)
    assert fused.mean[0] == pytest.approx(ref.mean[0], abs=1e-12)


def _correlated_pair(n_runs, rng, rho=0.9):
    """Two estimates of x = 0 whose errors correlate by rho, each with its own honest covariance."""
    P1, P2 = np.diag([1.0, 4.0]), np.diag([3.0, 1.0])
    L1, L2 = np.sqrt(P1), np.sqrt(P2)
    C = rho * L1 @ L2  # cross-covariance E[e1 e2^T]
    joint = np.block([[P1, C], [C.T, P2]])
    e = rng.multivariate_normal(np.zeros(4), joint, size=n_runs)
    return P1, P2, C, e[:, :2], e[:, 2:]


def test_naive_fusion_is_overconfident_and_intersection_is_consistent():
    rng = np.random.default_rng(7)
    runs = 400
    P1, P2, C, e1, e2 = _correlated_pair(runs, rng)
    lo, hi = chi2_interval(2, runs, 0.95)
    nees = {"naive": [], "ci": []}
    for a, b in zip(e1, e2, strict=True):
        g1, g2 = Gaussian(a, P1), Gaussian(b, P2)
        for name, g in (
            ("naive", fusion.independent([g1, g2])),
            ("ci", fusion.covariance_intersection([g1, g2]).belief),
        ):
            nees[name].append(g.mean @ np.linalg.solve(g.cov, g.mean))
    assert np.mean(nees["naive"]) > hi
    assert np.mean(nees["ci"]) <= hi
    # closed form: the CI estimate's true error covariance lies below the covariance it reports
    ci = fusion.covariance_intersection([Gaussian(np.zeros(2), P1), Gaussian(np.zeros(2), P2)])
    w = ci.omega
    K1 = ci.belief.cov @ (w[0] * np.linalg.inv(P1))
    K2 = ci.belief.cov @ (w[1] * np.linalg.inv(P2))
    true_cov = K1 @ P1 @ K1.T + K2 @ P2 @ K2.T + K1 @ C @ K2.T + K2 @ C.T @ K1.T
    assert np.all(np.linalg.eigvalsh(ci.belief.cov - true_cov) >= -1e-12)


@pytest.mark.parametrize("criterion", ["trace", "det"])
def test_intersection_weights_minimize_the_criterion(criterion):
    rng = np.random.default_rng(3)
    ests = [Gaussian(rng.standard_normal(3), _spd(rng, 3)) for _ in range(2)]
    res = fusion.covariance_intersection(ests, criterion=criterion)
    measure = np.trace if criterion == "trace" else np.linalg.det
    best = measure(res.belief.cov)
    for a in np.linspace(0.0, 1.0, 201):
        other = fusion.covariance_intersection(ests, omega=[a, 1.0 - a]).belief
        assert measure(other.cov) >= best - 1e-9
    assert res.omega.sum() == pytest.approx(1.0)


def test_intersection_of_three_matches_a_dense_grid():
    rng = np.random.default_rng(4)
    ests = [Gaussian(rng.standard_normal(2), _spd(rng, 2)) for _ in range(3)]
    res = fusion.covariance_intersection(ests)
    best = np.trace(res.belief.cov)
    grid = [(a, b) for a in np.linspace(0, 1, 41) for b in np.linspace(0, 1, 41) if a + b <= 1.0]
    values = [
        np.trace(fusion.covariance_intersection(ests, omega=[a, b, max(0.0, 1 - a - b)]).belief.cov)
        for a, b in grid
    ]
    assert best <= min(values) + 1e-6


def test_user_errors():
    prior = Gaussian(np.zeros(2), np.eye(2))
    with pytest.raises(InputError, match="Hs\\[0\\]"):
        fusion.centralized(prior, [np.zeros(1)], [np.zeros((1, 3))], [np.eye(1)])
    with pytest.raises(InputError, match="one length"):
        fusion.centralized(prior, [np.zeros(1)], [], [np.eye(1)])
    with pytest.raises(InputError, match="dimension"):
        fusion.decentralized(prior, [Gaussian(np.zeros(3), np.eye(3))])
    with pytest.raises(InputError, match="positive definite"):
        # local estimates less certain than the prior: they cannot come from it
        fusion.decentralized(prior, [Gaussian(np.zeros(2), 4 * np.eye(2))] * 2)
    with pytest.raises(InputError, match="criterion"):
        fusion.covariance_intersection([prior, prior], criterion="max")
    with pytest.raises(InputError, match="omega"):
        fusion.covariance_intersection([prior, prior], omega=[0.7, 0.7])
