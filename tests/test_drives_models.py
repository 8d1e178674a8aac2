"""Drive models: Jacobians against finite differences, inverse kinematics, closed forms, exact vs small-angle
updates, and consistency of dead reckoning's covariance over seeded Monte Carlo runs."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation import ekf, ukf
from locmap.estimation.gaussian import Gaussian
from locmap.estimation.jacobians import check_jacobians
from locmap.evaluation.consistency import chi2_interval
from locmap.models.drives import (
    Ackermann,
    AckermannRedundant,
    DifferentialDrive,
    Mecanum,
    OmniThree,
    Synchro,
    Tricycle,
)
from locmap.odometry.dead_reckoning import dead_reckon

# (drive factory by exact flag, a typical step's input, input noise of an input)
DRIVES = {
    "differential": (lambda e: DifferentialDrive(0.3, exact=e), [0.09, 0.11], lambda m, u: m.input_noise(u)),
    "ackermann": (lambda e: Ackermann(2.83, 0.76, exact=e), [0.5, 0.15], lambda m, u: m.input_noise(u)),
    "redundant": (
        lambda e: AckermannRedundant(2.8, 1.5, exact=e),
        [0.4, 0.45, 0.1],
        lambda m, u: m.input_noise(u),
    ),
    "tricycle": (lambda e: Tricycle(1.0, exact=e), [0.2, 0.3], lambda m, u: m.input_noise(u)),
    "synchro": (lambda e: Synchro(exact=e), [0.2, 0.1], lambda m, u: m.input_noise(u)),
    "omni": (lambda e: OmniThree(0.2, exact=e), [0.05, -0.03, 0.06], lambda m, u: m.input_noise(u)),
    "mecanum": (
        lambda e: Mecanum(0.2, 0.15, exact=e),
        [0.1, 0.15, 0.05, -0.02],
        lambda m, u: m.input_noise(u),
    ),
}


@pytest.mark.parametrize("name", sorted(DRIVES))
@pytest.mark.parametrize("exact", [True, False])
def test_jacobians_match_finite_differences(name, exact):
    make, u, _ = DRIVES[name]
    model = make(exact)
    for x in ([0.0, 0.0, 0.0], [1.0, -2.0, 2.5], [3.0, 1.0, -1.2]):
        for scale in (1.0, 1e-3):
            res = check_jacobians(model, np.array(x), np.array(u) * scale, atol=1e-7)
            assert res.passed, (name, x, scale, res)


@pytest.mark.parametrize("name", sorted(DRIVES))
def test_inverse_undoes_forward(name):
    make, u, _ = DRIVES[name]
    model = make(True)
    body = model.forward(np.array(u))
    np.testing.assert_allclose(model.forward(model.inverse(body)), body, atol=1e-12)


@pytest.mark.parametrize("name", sorted(DRIVES))
def test_exact_and_small_angle_updates_agree_as_the_step_shrinks(name):
    """The midpoint rule is third order: halving the step divides the one-step difference by about 8."""
    make, u, _ = DRIVES[name]
    x = np.array([0.5, -0.3, 0.8])
    body = make(True).forward(np.array(u))
    diffs = []
    for h in (0.4, 0.2, 0.1, 0.05):
        step = make(True).inverse(body * h)
        diffs.append(np.linalg.norm(make(True).f(x, step)[:2] - make(False).f(x, step)[:2]))
    ratios = np.array(diffs[:-1]) / np.array(diffs[1:])
    assert np.all((ratios > 7.0) & (ratios < 9.0)), ratios


def test_ackermann_constant_steering_closes_a_circle():
    """Closed form: at steering phi the rear axle circles with radius L / tan(phi)."""
    L, phi, n = 2.83, 0.2, 400
    car = Ackermann(L, encoder_offset=0.76)
    radius = L / np.tan(phi)
    d_enc = 2 * np.pi * radius * (1 - 0.76 / radius) / n  # the left encoder runs on the inner circle
    poses = dead_reckon(car, np.zeros(3), np.zeros((3, 3)), np.tile([d_enc, phi], (n // 2, 1))).poses
    np.testing.assert_allclose(poses[-1, :2], [0.0, 2 * radius], atol=1e-9)
    assert abs(abs(poses[-1, 2]) - np.pi) < 1e-9


def test_redundant_blend_has_smaller_turn_variance_than_either_estimate():
    car = AckermannRedundant(2.8, 1.5, k=1e-3, steering_std=0.01, nominal_step=0.1)
    u = np.array([0.1, 0.1, 0.0])
    J = car.forward_jacobian(u)
    var = (J @ car.input_noise(u) @ J.T)[1, 1]
    var_wheels = 2 * 1e-3 * 0.1 / 1.5**2
    var_steering = (0.1 * 0.01 / 2.8) ** 2
    assert var < min(var_wheels, var_steering)
    np.testing.assert_allclose(var, var_wheels * var_steering / (var_wheels + var_steering), rtol=1e-9)


def test_mecanum_moves_sideways_and_omni_rotates_in_place():
    m = Mecanum(0.2, 0.15)
    np.testing.assert_allclose(m.forward([-0.1, 0.1, 0.1, -0.1]), [0.0, 0.1, 0.0], atol=1e-15)
    np.testing.assert_allclose(
        m.f([0.0, 0.0, np.pi / 2], [-0.1, 0.1, 0.1, -0.1]), [-0.1, 0.0, np.pi / 2], atol=1e-15
    )
    o = OmniThree(0.2)
    np.testing.assert_allclose(o.forward([0.02, 0.02, 0.02]), [0.0, 0.0, 0.1], atol=1e-15)


def test_bad_inputs_raise_input_errors():
    with pytest.raises(InputError, match="wheelbase"):
        Ackermann(-1.0)
    with pytest.raises(InputError, match="u must have shape"):
        Tricycle(1.0).f(np.zeros(3), [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="angles"):
        OmniThree(0.2, angles=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("name", sorted(DRIVES))
def test_dead_reckoning_covariance_is_consistent(name):
    """NEES of the final pose, averaged over 300 seeded runs, inside its 99% chi-square interval."""
    make, u, noise = DRIVES[name]
    model = make(True)
    rng = np.random.default_rng(sorted(DRIVES).index(name))
    runs, steps = 300, 40
    u = np.tile(np.array(u, float), (steps, 1))
    U = noise(model, u)
    x0 = np.array([1.0, 2.0, 0.3])
    dr = dead_reckon(model, x0, np.zeros((3, 3)), u, U)
    truth = np.tile(x0, (runs, 1))
    chol = np.linalg.cholesky(U)
    for k in range(steps):
        w = np.einsum("ij,rj->ri", chol[k], rng.standard_normal((runs, u.shape[1])))
        truth = model.f(truth, u[k] + w)
    e = truth - dr.poses[-1]
    e[:, 2] = (e[:, 2] + np.pi) % (2 * np.pi) - np.pi
    nees = np.einsum("ri,ij,rj->r", e, np.linalg.inv(dr.covs[-1]), e)
    lo, hi = chi2_interval(3, runs, 0.99)
    assert lo < nees.mean() < hi, nees.mean()


@pytest.mark.parametrize("name", sorted(DRIVES))
def test_each_drive_runs_in_the_ekf_ukf_and_a_particle_set(name):
    """EKF and UKF predictions agree for a small step; particles propagated through f match their spread."""
    make, u, noise = DRIVES[name]
    model = make(True)
    u = np.array(u, float)
    U = noise(model, u)
    prior = Gaussian(np.array([0.0, 1.0, 0.4]), np.diag([1e-4, 1e-4, 1e-5]))
    a = ekf.predict(prior, model, u, U)
    b = ukf.predict(prior, model, u, U)
    np.testing.assert_allclose(a.mean, b.mean, atol=1e-4)
    scale = np.max(np.abs(a.cov))
    np.testing.assert_allclose(a.cov, b.cov, atol=0.02 * scale)
    rng = np.random.default_rng(1)
    n = 20000
    states = rng.multivariate_normal(prior.mean, prior.cov, n)
    inputs = u + rng.multivariate_normal(np.zeros(len(u)), U, n)
    moved = model.f(states, inputs)
    np.testing.assert_allclose(np.cov(moved.T), a.cov, atol=0.05 * scale)
