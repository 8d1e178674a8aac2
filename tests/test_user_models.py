"""Bringing one's own model: scalars for 1-D noise, one-state models in the UKF, the filter objects, the
generic particle filter ``lm.pf``, the top-level names, and module namespaces that list only the API."""

from __future__ import annotations

import importlib
import pkgutil

import numpy as np
import pytest
from scipy import stats

import locmap as lm
from conftest import reference
from locmap.errors import InputError
from locmap.estimation import ekf, kalman, ukf

DT = 0.1


def _cart(vectorized: bool):
    """x' = x + u dt; z = the distance to a beacon 2 m beside the rail at x = 5 m (nonlinear)."""
    if vectorized:
        return lm.FunctionModel(f=lambda x, u: x + u * DT, h=lambda x: np.hypot(x - 5.0, 2.0))

    class OneState:  # written for one state (n,): x[0] is a number, a batch (N, 1) breaks it
        def f(self, x, u):
            return np.array([x[0] + u[0] * DT])

        def h(self, x):
            return np.array([np.hypot(x[0] - 5.0, 2.0)])

    return OneState()


def test_scalar_noise_equals_the_one_by_one_matrix_in_kalman_ekf_and_ukf():
    prior = lm.Gaussian(np.array([1.0]), np.array([[2.0]]))
    for scalar, matrix in [(0.5, [[0.5]]), (np.float64(0.5), np.array([[0.5]]))]:
        a, ia = kalman.update(prior, [1.7], [[1.0]], scalar)
        b, ib = kalman.update(prior, [1.7], [[1.0]], matrix)
        assert np.array_equal(a.mean, b.mean) and np.array_equal(a.cov, b.cov) and ia.nis == ib.nis
        assert np.array_equal(kalman.predict(prior, [[1.0]], scalar).cov, [[2.5]])
    model = _cart(True)
    for module in (ekf, ukf):
        a, ia = module.update(prior, 4.5, model, 0.01)  # z and R as numbers
        b, ib = module.update(prior, np.array([4.5]), model, np.array([[0.01]]))
        assert np.array_equal(a.mean, b.mean) and np.array_equal(a.cov, b.cov) and ia.nis == ib.nis
        p = module.predict(prior, model, u=1.0, u_cov=0.04, Q=1e-3)
        q = module.predict(prior, model, u=np.array([1.0]), u_cov=np.array([[0.04]]), Q=np.array([[1e-3]]))
        np.testing.assert_allclose(p.cov, q.cov, rtol=1e-12)
        np.testing.assert_allclose(p.cov, [[2.0 + 0.04 * DT**2 + 1e-3]], rtol=1e-6)  # F P F^T + G U G^T + Q


def test_a_scalar_for_a_multidimensional_noise_is_refused_with_the_fix():
    prior = lm.Gaussian(np.zeros(2), np.eye(2))
    with pytest.raises(InputError, match=r"R is a scalar but the noise is 2-dimensional.*var \* np.eye\(2\)"):
        kalman.update(prior, [0.0, 0.0], np.eye(2), 0.5)


def test_scalar_r_matches_filterpy():
    filterpy = reference("filterpy.kalman")
    kf = filterpy.KalmanFilter(dim_x=2, dim_z=1)
    kf.x, kf.P, kf.F = np.array([[0.0], [1.0]]), np.eye(2) * 4.0, np.array([[1.0, DT], [0.0, 1.0]])
    kf.H, kf.Q, kf.R = np.array([[1.0, 0.0]]), np.eye(2) * 1e-3, 0.25
    belief = lm.Gaussian(np.array([0.0, 1.0]), np.eye(2) * 4.0)
    for z in (0.3, 0.2, 0.45):
        kf.predict()
        kf.update(z)
        belief = kalman.predict(belief, kf.F, 1e-3 * np.eye(2))
        belief, _ = kalman.update(belief, z, kf.H, 0.25)
    np.testing.assert_allclose(belief.mean, kf.x[:, 0], rtol=1e-12)
    np.testing.assert_allclose(belief.cov, kf.P, rtol=1e-12)


def test_the_ukf_evaluates_a_one_state_model_point_by_point_with_the_same_result():
    prior = lm.Gaussian(np.array([1.0]), np.array([[0.5]]))
    one, vec = _cart(False), _cart(True)
    a = ukf.predict(prior, one, u=[1.0], Q=[[1e-3]])
    b = ukf.predict(prior, vec, u=[1.0], Q=[[1e-3]])
    np.testing.assert_allclose(a.mean, b.mean, rtol=1e-14)
    np.testing.assert_allclose(a.cov, b.cov, rtol=1e-14)
    (a, ia), (b, ib) = ukf.update(a, [3.9], one, [[0.01]]), ukf.update(b, [3.9], vec, [[0.01]])
    np.testing.assert_allclose(a.mean, b.mean, rtol=1e-14)
    assert ia.nis == pytest.approx(ib.nis, rel=1e-12)


def test_a_ukf_model_of_the_wrong_shape_says_what_is_expected():
    bad = lm.FunctionModel(f=lambda x, u: np.array([x[0], x[0]]))  # 2 components for a 1-D state
    with pytest.raises(InputError, match=r"model.f on the sigma points.*vectorized.*single state"):
        ukf.predict(lm.Gaussian(np.zeros(1), np.eye(1)), bad)


def test_ekf_object_matches_the_functions_and_filterpy_on_a_users_1d_model():
    filterpy = reference("filterpy.kalman")
    model = _cart(True)
    f = lm.EKF(model, x0=0.0, P0=1.0, Q=1e-4, R=0.01)  # numbers for a 1-D state
    belief = lm.Gaussian(np.zeros(1), np.eye(1))
    ref = filterpy.ExtendedKalmanFilter(dim_x=1, dim_z=1)
    ref.x, ref.P, ref.F, ref.Q, ref.R = np.zeros((1, 1)), np.eye(1), np.eye(1), 1e-4 * np.eye(1), 0.01

    def hx(x):
        return np.hypot(x - 5.0, 2.0)

    def jac(x):
        return (x - 5.0) / np.hypot(x - 5.0, 2.0)

    for z in [4.9, 4.65, 4.6, 4.4]:
        f.predict(u=1.0)
        info = f.update(z)
        belief = ekf.predict(belief, model, u=[1.0], Q=[[1e-4]])
        belief, expected = ekf.update(belief, np.array([z]), model, np.array([[0.01]]))
        assert np.array_equal(f.x, belief.mean) and np.array_equal(f.P, belief.cov)
        assert info.nis == expected.nis and f.info is info
        ref.x = ref.x + DT  # filterpy's predict is linear: move the mean by f
        ref.predict()
        ref.update(
            np.array([[z]]), lambda x: np.atleast_2d(jac(x[0, 0])), lambda x: np.atleast_2d(hx(x[0, 0]))
        )
        np.testing.assert_allclose(f.x, ref.x[:, 0], rtol=1e-6)
        np.testing.assert_allclose(f.P, ref.P, rtol=1e-5)


def test_ukf_object_and_a_missing_r():
    model = _cart(False)
    f = lm.UKF(model, x0=[0.0], P0=[[1.0]], Q=1e-4)
    f.predict(u=1.0)
    with pytest.raises(InputError, match="needs the measurement noise R"):
        f.update(4.9)
    b = ukf.predict(lm.Gaussian(np.zeros(1), np.eye(1)), _cart(True), u=[1.0], Q=[[1e-4]])
    info = f.update(4.9, R=0.01)
    b, expected = ukf.update(b, [4.9], _cart(True), [[0.01]])
    np.testing.assert_allclose(f.x, b.mean, rtol=1e-13)
    assert info.nis == pytest.approx(expected.nis, rel=1e-12)


def _gaussian_likelihood(x, z):
    return stats.norm.pdf(z, x[:, 0], 1.0)


def test_pf_update_gives_the_closed_form_posterior_and_evidence():
    """Prior N(0, 1), z = x + v with v ~ N(0, 1), z = 1: posterior N(0.5, 0.5), p(z) = N(1; 0, 2)."""
    rng = np.random.default_rng(0)
    P = 20000
    particles = rng.normal(0.0, 1.0, size=(P, 1))
    weights, info = lm.pf.update(np.full(P, 1.0 / P), _gaussian_likelihood, particles, 1.0)
    post = lm.pf.estimate(particles, weights)
    se = np.sqrt(0.5 / info.ess)  # standard error of a weighted mean
    assert abs(post.mean[0] - 0.5) < 4 * se
    assert post.cov[0, 0] == pytest.approx(0.5, abs=8 * 0.5 * np.sqrt(2.0 / info.ess))
    assert info.log_likelihood == pytest.approx(stats.norm.logpdf(1.0, 0.0, np.sqrt(2.0)), abs=0.02)
    assert weights.sum() == pytest.approx(1.0) and 0.5 * P < info.ess < P


def test_pf_update_in_log_space_survives_tiny_likelihoods_and_one_state_functions_agree():
    rng = np.random.default_rng(1)
    particles = rng.normal(0.0, 1.0, size=(500, 1))
    w0 = np.full(500, 1 / 500)
    log_ll = lambda x, z: -1e5 - 0.5 * (z - x[:, 0]) ** 2  # exp() underflows to 0
    a, ia = lm.pf.update(w0, log_ll, particles, 1.0, log=True)
    b, _ = lm.pf.update(w0, lambda x, z: np.exp(-0.5 * (z - x[:, 0]) ** 2), particles, 1.0)
    np.testing.assert_allclose(a, b, rtol=1e-9)
    one = lambda x, z: float(np.exp(-0.5 * (z - x[0]) ** 2))  # written for one particle
    c, _ = lm.pf.update(w0, one, particles, 1.0)
    np.testing.assert_allclose(c, b, rtol=1e-12)
    assert ia.log_likelihood < -1e5
    with pytest.raises(InputError, match="zero likelihood under every particle"):
        lm.pf.update(w0, lambda x, z: np.zeros(len(x)), particles, 1.0)


def test_pf_predict_moves_by_f_and_adds_q():
    rng = np.random.default_rng(2)
    F = np.array([[1.0, DT], [0.0, 1.0]])
    particles = rng.multivariate_normal([0.0, 1.0], np.diag([0.1, 0.2]), size=40000)
    Q = np.diag([1e-2, 5e-2])
    moved = lm.pf.predict(particles, lambda x, u: x @ F.T, Q=Q, rng=rng)
    expected = F @ np.diag([0.1, 0.2]) @ F.T + Q
    np.testing.assert_allclose(np.cov(moved.T), expected, atol=6 * np.sqrt(2.0 / 40000) * 0.3)
    one = lm.pf.predict(particles[:50], lambda x, u: F @ x)  # one-particle f, no noise
    np.testing.assert_allclose(one, particles[:50] @ F.T, rtol=1e-14)
    with pytest.raises(InputError, match="Q needs a random generator"):
        lm.pf.predict(particles, lambda x, u: x, Q=Q)


def test_pf_resample_below_the_threshold_only():
    rng = np.random.default_rng(3)
    particles = np.arange(10.0)[:, None]
    even = np.full(10, 0.1)
    same, w, done = lm.pf.resample(particles, even, rng)
    assert not done and same is particles or np.array_equal(same, particles)
    peaked = np.array([0.91] + [0.01] * 9)
    drawn, w, done = lm.pf.resample(particles, peaked, rng)
    assert done and np.all(w == 0.1) and np.sum(drawn[:, 0] == 0.0) >= 9  # systematic: floor(M w) copies


def test_a_users_1d_particle_filter_tracks_the_cart():
    rng = np.random.default_rng(4)
    particles = rng.normal(0.0, 1.0, size=(2000, 1))
    weights = np.full(2000, 1 / 2000)
    x = 0.0
    for _ in range(40):
        x += DT
        particles = lm.pf.predict(particles, lambda p, u: p + u * DT, u=1.0, Q=0.005**2, rng=rng)
        z = np.hypot(x - 5.0, 2.0) + rng.normal(0.0, 0.1)
        like = lambda p, z: stats.norm.pdf(z, np.hypot(p[:, 0] - 5.0, 2.0), 0.1)
        weights, _ = lm.pf.update(weights, like, particles, z)
        particles, weights, _ = lm.pf.resample(particles, weights, rng)
    est = lm.pf.estimate(particles, weights)
    assert abs(est.mean[0] - x) < 3 * np.sqrt(est.cov[0, 0]) + 0.05


def test_top_level_names_for_users():
    assert lm.FunctionModel is ekf.FunctionModel
    assert lm.KalmanFilter is kalman.KalmanFilter
    assert lm.EKF.__module__ == lm.UKF.__module__ == "locmap.estimation.filters"
    assert lm.pf.update and lm.pf is importlib.import_module("locmap.estimation.pf")


@pytest.mark.parametrize(
    "name", [m.name for m in pkgutil.iter_modules(lm.estimation.__path__, "locmap.estimation.")]
)
def test_estimation_modules_list_only_their_api(name):
    module = importlib.import_module(name)
    assert dir(module) == sorted(module.__all__)


def test_dir_of_kalman_and_packages_shows_no_imported_helpers():
    for helper in ("np", "cho_factor", "dpotrf", "operator", "annotations"):
        assert helper not in dir(lm.kalman)
    for package in (lm, lm.models, lm.estimation, lm.localization):
        assert "exports" not in dir(package) and "annotations" not in dir(package)
