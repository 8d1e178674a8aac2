"""Generic data association: nearest neighbour and JCBB on a pose-only localization state with clutter."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation.association import JointInnovation, jcbb, nearest_neighbour
from locmap.estimation.gating import chi2_threshold
from locmap.estimation.jacobians import numerical_jacobian
from locmap.geometry.angles import wrap
from locmap.models.sensors import RangeBearing

SENSOR = RangeBearing()
R = np.diag([0.05**2, np.deg2rad(1.0) ** 2])


def _pose_only(pose, P, landmarks, Z):
    """The association problem of a localization filter: state = the pose, landmarks known."""
    zhat = SENSOR.h(pose, landmarks)
    H, _ = SENSOR.jacobians(pose, landmarks)
    nu = SENSOR.residual(Z[:, None, :], zhat[None, :, :])
    return JointInnovation(nu, H, P, R)


def _brute_force(ji, gate):
    """Every one-to-one assignment: the most pairs individually and jointly compatible (final set), ties to
    the smallest joint NIS, the joint NIS from a dense stacked S."""
    d2 = ji.mahalanobis()
    k, m = d2.shape
    best, best_nis = [], np.inf
    for choice in itertools.product(range(-1, m), repeat=k):
        pairs = [(i, j) for i, j in enumerate(choice) if j >= 0]
        used = [j for _, j in pairs]
        if (
            not pairs
            or len(set(used)) < len(used)
            or any(d2[i, j] > chi2_threshold(gate, 2) for i, j in pairs)
        ):
            continue
        H = np.concatenate([ji.H[j] for _, j in pairs])
        S = H @ ji.P @ H.T + np.kron(np.eye(len(pairs)), ji.R)
        nu = np.concatenate([ji.nu[i, j] for i, j in pairs])
        nis = nu @ np.linalg.solve(S, nu)
        if nis <= chi2_threshold(gate, 2 * len(pairs)) and (
            len(pairs) > len(best) or (len(pairs) == len(best) and nis < best_nis)
        ):
            best, best_nis = pairs, nis
    slots = np.full(k, -1)
    for i, j in best:
        slots[i] = j
    return slots


def _arc():
    """Landmarks on an arc at 0, 9, 14 and 30 degrees, 5 m away; the pose's heading uncertain (8 deg)."""
    angles = np.deg2rad([0.0, 9.0, 14.0, 30.0])
    return 5.0 * np.column_stack([np.cos(angles), np.sin(angles)]), np.diag(
        [1e-4, 1e-4, np.deg2rad(8.0) ** 2]
    )


def test_jcbb_right_where_nearest_neighbour_goes_wrong_under_a_common_heading_error_and_clutter():
    """The pose is 6 degrees off in heading: the readings of the 0 and 14 degree landmarks lie nearest the 9
    and 14 degree ones. Only the true pairing explains both with one heading error; the clutter stays
    unpaired."""
    land, P = _arc()
    truth = np.array([0.0, 0.0, np.deg2rad(-6.0)])
    Z = np.vstack([SENSOR.h(truth, land[[0, 2]]), [[3.0, 0.9], [7.5, -1.2]]])  # two clutter readings
    ji = _pose_only(np.zeros(3), P, land, Z)
    d2 = ji.mahalanobis()
    nn = nearest_neighbour(d2, 0.99)
    jc = jcbb(d2, ji.joint_nis, 0.99)
    np.testing.assert_array_equal(jc, [0, 2, -1, -1])
    np.testing.assert_array_equal(nn, [1, 2, -1, -1])
    # JCBB's hypothesis is jointly compatible, nearest neighbour's is not
    assert ji.joint_nis([(0, 0), (1, 2)]) <= chi2_threshold(0.99, 4) < ji.joint_nis([(0, 1), (1, 2)])


def test_jcbb_beats_nearest_neighbour_in_seeded_monte_carlo_with_clutter():
    """Random heading errors from the prior, three true readings of the arc and two clutter readings per
    trial: JCBB gets the whole scan right far more often than nearest neighbour (57 and 24 of 60 here)."""
    land, P = _arc()
    rng = np.random.default_rng(3)
    right = {"nn": 0, "jcbb": 0}
    trials = 60
    for _ in range(trials):
        truth = np.array([0.0, 0.0, rng.normal(0.0, np.deg2rad(8.0))])
        seen = np.sort(rng.choice(4, 3, replace=False))
        Z = SENSOR.h(truth, land[seen]) + rng.normal(0.0, np.sqrt(np.diag(R)), (3, 2))
        clutter = np.column_stack([rng.uniform(1.0, 9.0, 2), rng.uniform(-np.pi, np.pi, 2)])
        ji = _pose_only(np.zeros(3), P, land, np.vstack([Z, clutter]))
        d2 = ji.mahalanobis()
        want = np.concatenate([seen, [-1, -1]])
        right["nn"] += np.array_equal(nearest_neighbour(d2), want)
        right["jcbb"] += np.array_equal(jcbb(d2, ji.joint_nis), want)
    assert right["jcbb"] >= 0.9 * trials
    assert right["nn"] <= 0.6 * trials


@pytest.mark.parametrize("seed", range(4))
def test_jcbb_equals_brute_force_enumeration(seed):
    rng = np.random.default_rng(seed)
    land = rng.uniform([2.0, -3.0], [6.0, 3.0], size=(4, 2))
    P = np.diag([0.01, 0.01, 0.01])
    truth = np.array([0.05, -0.05, rng.normal(0.0, 0.08)])
    Z = SENSOR.h(truth, land[rng.permutation(4)[:3]]) + rng.normal(0.0, [0.05, 0.017], size=(3, 2))
    ji = _pose_only(np.zeros(3), P, land, np.vstack([Z, [4.0, 0.5]]))
    np.testing.assert_array_equal(jcbb(ji.mahalanobis(), ji.joint_nis), _brute_force(ji, 0.99))


def test_joint_nis_and_distances_match_a_dense_numerical_linearization():
    rng = np.random.default_rng(1)
    land = rng.uniform([2.0, -3.0], [6.0, 3.0], size=(3, 2))
    pose = np.array([0.3, -0.2, 0.1])
    A = rng.normal(size=(3, 3))
    P = 0.01 * A @ A.T + 1e-3 * np.eye(3)
    Z = SENSOR.h(pose + [0.05, 0.0, 0.03], land)
    ji = _pose_only(pose, P, land, Z)
    pairs = [(0, 2), (1, 0), (2, 1)]
    H = numerical_jacobian(lambda x: np.concatenate([SENSOR.h(x, land[j]) for _, j in pairs]), pose)
    nu = np.concatenate([Z[i] - SENSOR.h(pose, land[j]) for i, j in pairs]).reshape(-1, 2)
    nu[:, 1] = wrap(nu[:, 1])
    S = H @ P @ H.T + np.kron(np.eye(3), R)
    assert ji.joint_nis(pairs) == pytest.approx(nu.ravel() @ np.linalg.solve(S, nu.ravel()), rel=1e-6)
    d2 = ji.mahalanobis()
    for (i, j), e, Sj in zip(pairs, nu, S.reshape(3, 2, 3, 2)[np.arange(3), :, np.arange(3), :], strict=True):
        assert d2[i, j] == pytest.approx(e @ np.linalg.solve(Sj, e), rel=1e-6)


def test_nearest_neighbour_is_greedy_one_to_one_inside_the_gate():
    g = chi2_threshold(0.99, 2)
    d2 = np.array([[1.0, 0.5, 50.0], [0.2, 3.0, 50.0], [50.0, 50.0, g + 1e-6]])
    # closest first: (1, 0) 0.2, then (0, 1) 0.5; reading 2's only candidate is just outside the gate
    np.testing.assert_array_equal(nearest_neighbour(d2, 0.99), [1, 0, -1])
    np.testing.assert_array_equal(nearest_neighbour(np.array([[0.1], [0.05]])), [-1, 0])
    np.testing.assert_array_equal(nearest_neighbour(np.empty((2, 0))), [-1, -1])


def test_bad_inputs_are_input_errors():
    with pytest.raises(InputError, match="d2"):
        nearest_neighbour(np.zeros(3))
    with pytest.raises(InputError, match="d2"):
        jcbb(np.array([[np.nan]]), lambda pairs: 0.0)
    with pytest.raises(InputError, match="max_nodes"):
        jcbb(np.zeros((1, 1)), lambda pairs: 0.0, max_nodes=0)
    with pytest.raises(InputError, match="H must"):
        JointInnovation(np.zeros((2, 3, 2)), np.zeros((2, 2, 3)), np.eye(3), R)
    with pytest.raises(InputError, match="gate"):
        nearest_neighbour(np.zeros((1, 1)), gate=1.5)
