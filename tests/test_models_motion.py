"""Unicycle increment model and differential drive: closed forms, Jacobians by finite differences, the
order of the small-angle approximation, batching, and the consistency of the propagated wheel noise."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from locmap.errors import InputError
from locmap.estimation.interfaces import MotionModel
from locmap.geometry.angles import wrap
from locmap.models.drives import DifferentialDrive
from locmap.models.motion import Unicycle, velocity_increment, wrap_heading


def numjac(fun, x, eps=1e-6, diff=None):
    """Central differences d fun / dx, (k, n); ``diff(a, b)`` replaces a - b (to wrap angles)."""
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = eps
        a, b = fun(x + dx), fun(x - dx)
        cols.append((a - b if diff is None else diff(a, b)) / (2 * eps))
    return np.stack(cols, axis=-1)


def state_diff(a, b):
    d = a - b
    d[..., 2] = wrap(d[..., 2])
    return d


POSES = [np.array([0.3, -1.2, 0.4]), np.array([-2.0, 5.0, 3.0]), np.array([1.0, 1.0, -2.9])]
INPUTS = [
    np.array([0.5, 0.3]),
    np.array([-0.2, 1.7]),
    np.array([0.4, 0.0]),
    np.array([0.4, 1e-7]),
    np.array([1.0, -3e-4]),
    np.array([0.0, 0.5]),
]


@pytest.mark.parametrize("exact", [True, False])
@pytest.mark.parametrize("x", POSES)
@pytest.mark.parametrize("u", INPUTS)
def test_unicycle_jacobians_match_finite_differences(exact, x, u):
    model = Unicycle(exact=exact)
    F, G = model.jacobians(x, u)
    assert F.shape == (3, 3) and G.shape == (3, 2)
    np.testing.assert_allclose(F, numjac(lambda xx: model.f(xx, u), x, diff=state_diff), atol=1e-8)
    np.testing.assert_allclose(G, numjac(lambda uu: model.f(x, uu), u, diff=state_diff), atol=1e-8)


def test_unicycle_is_a_motion_model_and_wraps():
    model = Unicycle()
    assert isinstance(model, MotionModel)
    x = model.f([0.0, 0.0, 3.0], [0.0, 0.5])
    assert x[2] == pytest.approx(3.5 - 2 * np.pi)
    np.testing.assert_allclose(model.normalize([[1.0, 2.0, 7.0]]), [[1.0, 2.0, 7.0 - 2 * np.pi]])


def test_wrap_heading_wraps_only_the_pose_heading():
    state = np.array([1.0, 2.0, 4.0, 9.0, -9.0])  # a pose and a landmark, as in EKF-SLAM
    np.testing.assert_allclose(wrap_heading(state), [1.0, 2.0, 4.0 - 2 * np.pi, 9.0, -9.0])
    assert state[2] == 4.0  # a copy
    np.testing.assert_allclose(
        DifferentialDrive(0.3).normalize([0.0, 0.0, -4.0]), [0.0, 0.0, 2 * np.pi - 4.0]
    )
    with pytest.raises(InputError, match="n >= 3"):
        wrap_heading([1.0, 2.0])


def test_exact_update_follows_the_arc():
    # closed form on the circle of radius R = ds / dtheta
    x = np.array([1.0, -2.0, 0.7])
    ds, dth = 2.0, 1.3
    R = ds / dth
    expected = [
        x[0] + R * (np.sin(x[2] + dth) - np.sin(x[2])),
        x[1] - R * (np.cos(x[2] + dth) - np.cos(x[2])),
    ]
    np.testing.assert_allclose(Unicycle().f(x, [ds, dth])[:2], expected, atol=1e-12)
    # a full circle comes back to the start
    np.testing.assert_allclose(Unicycle().f(x, [2 * np.pi * 3.0, 2 * np.pi]), x, atol=1e-12)


def test_straight_line_limit_is_smooth():
    x = np.array([0.5, 0.5, -1.0])
    straight = x + [3.0 * np.cos(-1.0), 3.0 * np.sin(-1.0), 0.0]
    for exact in (True, False):
        np.testing.assert_allclose(Unicycle(exact).f(x, [3.0, 0.0]), straight, atol=1e-15)
    # near dtheta = 0 the input Jacobian is the series -1.5 sin(mid) - ds dtheta / 12 cos(mid) + O(dtheta^2)
    model = Unicycle()
    for dth in (1e-5, 1e-12, -1e-12, -3e-5):
        G = model.jacobians(x, [3.0, dth])[1]
        assert G[0, 1] == pytest.approx(
            -1.5 * np.sin(-1.0 + dth / 2) - 3.0 * dth / 12 * np.cos(-1.0), abs=10 * dth**2 + 1e-15
        )
    # and it does not jump where the series takes over (|dtheta / 2| = 1e-4)
    below, above = (model.jacobians(x, [3.0, 2e-4 * (1 + e)])[1] for e in (-1e-9, 1e-9))
    np.testing.assert_allclose(below, above, atol=1e-12)


def test_small_angle_error_is_third_order_per_step_and_second_order_over_a_path():
    x = np.array([0.0, 0.0, 0.3])
    exact, approx = Unicycle(True), Unicycle(False)
    steps = np.array([0.4, 0.2, 0.1, 0.05])
    # one step u = h [1, 0.8]: the difference is |ds| dtheta^2 / 24 + O(h^5)
    inputs = steps[:, None] * np.array([1.0, 0.8])
    local = np.linalg.norm(exact.f(x, inputs) - approx.f(x, inputs), axis=1)
    np.testing.assert_allclose(local, steps * (0.8 * steps) ** 2 / 24, rtol=0.01)
    assert np.polyfit(np.log(steps), np.log(local), 1)[0] == pytest.approx(3.0, abs=0.05)
    # a fixed arc (length 2, turn 1.6) cut into n steps: the midpoint rule converges at order 2
    truth = exact.f(x, [2.0, 1.6])
    ns = np.array([4, 8, 16, 32])
    errors = []
    for n in ns:
        p = x
        for _ in range(n):
            p = approx.f(p, [2.0 / n, 1.6 / n])
        errors.append(np.linalg.norm(p - truth))
    assert np.polyfit(np.log(ns), np.log(errors), 1)[0] == pytest.approx(-2.0, abs=0.05)
    # the exact update composes: n exact steps land on the single-step result
    p = x
    for _ in range(7):
        p = exact.f(p, [2.0 / 7, 1.6 / 7])
    np.testing.assert_allclose(p, truth, atol=1e-12)


def test_batched_update_and_jacobians_agree_with_single_states():
    rng = np.random.default_rng(4)
    X = rng.normal(size=(5, 4, 3))
    U = rng.normal(size=(5, 4, 2))
    for model in (Unicycle(True), Unicycle(False), DifferentialDrive(0.3, E_d=1.1, E_b=0.9)):
        out = model.f(X, U)
        F, G = model.jacobians(X, U)
        assert out.shape == (5, 4, 3) and F.shape == (5, 4, 3, 3) and G.shape == (5, 4, 3, 2)
        for i, j in np.ndindex(5, 4):
            np.testing.assert_allclose(out[i, j], model.f(X[i, j], U[i, j]), atol=1e-14)
            Fi, Gi = model.jacobians(X[i, j], U[i, j])
            np.testing.assert_allclose(F[i, j], Fi, atol=1e-14)
            np.testing.assert_allclose(G[i, j], Gi, atol=1e-14)
    # particles (P, 3) under one input
    P = rng.normal(size=(50, 3))
    np.testing.assert_allclose(Unicycle().f(P, [0.3, 0.1])[17], Unicycle().f(P[17], [0.3, 0.1]))


def test_unicycle_input_noise():
    model = Unicycle()
    U = model.input_noise([[2.0, -0.5], [0.0, 0.0]], alpha=(0.1, 0.01, 0.02, 0.003), floor=(1e-6, 1e-7))
    np.testing.assert_allclose(U[0], np.diag([0.02 * 2 + 0.003 * 0.5, 0.1 * 0.5 + 0.01 * 2]))
    np.testing.assert_allclose(U[1], np.diag([1e-6, 1e-7]))
    # linear in the magnitudes: two half steps accumulate the variance of the whole step
    u = np.array([0.8, 0.4])
    np.testing.assert_allclose(2 * model.input_noise(u / 2, floor=0), model.input_noise(u, floor=0))
    with pytest.raises(InputError, match="alpha"):
        model.input_noise(u, alpha=(1, 2, 3))
    with pytest.raises(InputError, match="floor"):
        model.input_noise(u, floor=-1.0)


def test_velocity_increment_and_shape_errors():
    np.testing.assert_allclose(velocity_increment(0.5, -0.2, 0.1), [0.05, -0.02])
    np.testing.assert_allclose(velocity_increment([1.0, 2.0], 0.5, 2.0), [[2.0, 1.0], [4.0, 1.0]])
    with pytest.raises(InputError, match="x must have shape"):
        Unicycle().f([1.0, 2.0], [0.1, 0.0])
    with pytest.raises(InputError, match="u must have shape"):
        Unicycle().jacobians([1.0, 2.0, 0.0], [0.1])


# --- differential drive -------------------------------------------------------------------------------------


def test_differential_drive_closed_forms():
    drive = DifferentialDrive(wheel_base=0.4)
    assert isinstance(drive, MotionModel)
    np.testing.assert_allclose(drive.forward([0.3, 0.3]), [0.3, 0.0])  # equal wheels: straight
    np.testing.assert_allclose(drive.forward([-0.3, 0.3]), [0.0, 0.3 / 0.2])  # opposite: spin by d / (b/2)
    np.testing.assert_allclose(drive.f([1.0, 2.0, 0.5], [-0.3, 0.3]), [1.0, 2.0, 0.5 + 1.5])
    np.testing.assert_allclose(
        drive.f([1.0, 2.0, 0.5], [0.3, 0.3]), [1.0 + 0.3 * np.cos(0.5), 2.0 + 0.3 * np.sin(0.5), 0.5]
    )
    # (12.18): ds = (dR + dL)/2, dtheta = (dR - dL)/b; a turn of radius rho: wheels at rho -+ b/2
    rho, phi = 1.5, 0.7
    np.testing.assert_allclose(drive.forward([(rho - 0.2) * phi, (rho + 0.2) * phi]), [rho * phi, phi])


def test_differential_drive_round_trip_and_errors():
    rng = np.random.default_rng(1)
    wheels = rng.normal(size=(20, 2))
    for drive in (DifferentialDrive(0.3), DifferentialDrive(0.3, E_d=1.05, E_b=0.97)):
        np.testing.assert_allclose(drive.inverse(drive.forward(wheels)), wheels, atol=1e-13)
        np.testing.assert_allclose(drive.forward(drive.inverse(wheels)), wheels, atol=1e-13)
    # systematic errors: c_R / c_L = E_d at unchanged mean diameter, turn divided by E_b b
    drive = DifferentialDrive(0.3, E_d=1.05, E_b=0.97)
    c_l, c_r = drive.wheel_scales
    assert c_r / c_l == pytest.approx(1.05) and (c_l + c_r) / 2 == pytest.approx(1.0)
    np.testing.assert_allclose(drive.forward([1.0, 1.0]), [1.0, (c_r - c_l) / (0.97 * 0.3)])
    np.testing.assert_allclose(DifferentialDrive(0.3, E_b=1.2).forward([-0.1, 0.1]), [0.0, 0.2 / 0.36])
    assert drive.nominal() == DifferentialDrive(0.3)
    with pytest.raises(InputError, match="wheel_base"):
        DifferentialDrive(0.0)
    with pytest.raises(InputError, match="E_d"):
        DifferentialDrive(0.3, E_d=-1.0)


@pytest.mark.parametrize("exact", [True, False])
@pytest.mark.parametrize("u", [[0.3, 0.5], [0.2, 0.2], [-0.1, 0.1], [0.4, 0.4 + 1e-6]])
def test_differential_drive_jacobians(exact, u):
    drive = DifferentialDrive(0.35, E_d=1.02, E_b=1.03, exact=exact)
    x = np.array([0.5, -0.2, 2.5])
    F, G = drive.jacobians(x, u)
    assert G.shape == (3, 2)
    np.testing.assert_allclose(F, numjac(lambda xx: drive.f(xx, u), x, diff=state_diff), atol=1e-8)
    np.testing.assert_allclose(G, numjac(lambda uu: drive.f(x, uu), np.array(u), diff=state_diff), atol=1e-8)
    np.testing.assert_allclose(drive.forward_jacobian(u), numjac(drive.forward, np.array(u)), atol=1e-9)


def test_ticks_and_wheel_noise():
    drive = DifferentialDrive(0.3, wheel_radius=0.05, ticks_per_rev=512)
    np.testing.assert_allclose(drive.wheels_from_ticks([512, -256]), [2 * np.pi * 0.05, -np.pi * 0.05])
    with pytest.raises(InputError, match="wheel_radius"):
        DifferentialDrive(0.3).wheels_from_ticks([1, 2])
    U = drive.input_noise([[0.2, -0.4]], k_left=1e-3, k_right=2e-3)
    np.testing.assert_allclose(U, [np.diag([2e-4, 8e-4])])
    np.testing.assert_allclose(drive.input_noise([0.0, 0.1], 1e-3, floor=1e-9), np.diag([1e-9, 1e-4]))


def test_propagated_wheel_noise_is_consistent():
    """Monte Carlo: P = F P F^T + G U G^T against the spread of poses driven with wheel noise ~ N(0, U)."""
    rng = np.random.default_rng(11)
    drive = DifferentialDrive(0.3)
    runs, steps, k = 200, 150, 1e-5
    t = np.arange(steps) * 0.1
    wheels = np.column_stack([0.05 + 0.02 * np.sin(t), 0.05 + 0.02 * np.cos(0.7 * t)])
    truth = np.zeros((runs, 3))
    est = np.zeros(3)
    P = np.zeros((3, 3))
    nees = []
    for i, u in enumerate(wheels):
        U = drive.input_noise(u, k)
        truth = drive.f(truth, u + rng.standard_normal((runs, 2)) * np.sqrt(np.diag(U)))
        F, G = drive.jacobians(est, u)
        P = F @ P @ F.T + G @ U @ G.T
        est = drive.f(est, u)
        if (i + 1) % 50 == 0:
            e = state_diff(truth, est)
            nees.append(np.einsum("ri,ij,rj->r", e, np.linalg.inv(P), e).mean())
    lo, hi = stats.chi2.ppf([0.001, 0.999], 3 * runs) / runs
    assert all(lo < v < hi for v in nees), (nees, lo, hi)
