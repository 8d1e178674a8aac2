"""EKF-SLAM data association: JCBB against brute-force enumeration, and where nearest neighbour fails."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation.gating import chi2_threshold
from locmap.estimation.jacobians import numerical_jacobian
from locmap.geometry.angles import wrap
from locmap.models.motion import Unicycle
from locmap.models.sensors import RangeBearing
from locmap.slam.ekf_slam import EkfSlam

SENSOR = RangeBearing()
R = np.diag([0.05**2, np.deg2rad(1.0) ** 2])


def _slam(landmarks, heading_var=1e-6):
    slam = EkfSlam([0.0, 0.0, 0.0], np.diag([1e-4, 1e-4, heading_var]), SENSOR, R)
    for lm in landmarks:
        slam.add_landmark(SENSOR.h(np.zeros(3), lm))
    return slam


def _dense_joint_nis(slam, Z, pairs):
    x, P = slam.mean, slam.cov

    def h(s):
        return np.concatenate([SENSOR.h(s[:3], s[3 + 2 * j : 5 + 2 * j]) for _, j in pairs])

    H = numerical_jacobian(h, x)
    S = H @ P @ H.T + np.kron(np.eye(len(pairs)), R)
    nu = (np.concatenate([Z[i] for i, _ in pairs]) - h(x)).reshape(-1, 2)
    nu[:, 1] = wrap(nu[:, 1])
    nu = nu.ravel()
    return nu @ np.linalg.solve(S, nu)


def _brute_force(slam, Z, gate):
    """Every assignment (each reading to a landmark or none, landmarks once): the most pairs that are
    individually and jointly compatible, ties to the smallest joint NIS."""
    k, m = len(Z), slam.size
    d2 = slam.mahalanobis(Z)
    best, best_nis = [], np.inf
    for choice in itertools.product(range(-1, m), repeat=k):
        used = [j for j in choice if j >= 0]
        pairs = [(i, j) for i, j in enumerate(choice) if j >= 0]
        if not pairs or len(set(used)) < len(used):
            continue
        if any(d2[i, j] > chi2_threshold(gate, 2) for i, j in pairs):
            continue
        nis = _dense_joint_nis(slam, Z, pairs)
        if nis > chi2_threshold(gate, 2 * len(pairs)):
            continue
        if len(pairs) > len(best) or (len(pairs) == len(best) and nis < best_nis):
            best, best_nis = pairs, nis
    slots = np.full(k, -1)
    for i, j in best:
        slots[i] = j
    return slots


@pytest.mark.parametrize("seed", range(4))
def test_jcbb_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    land = rng.uniform([2.0, -3.0], [6.0, 3.0], size=(4, 2))
    slam = _slam(land, heading_var=0.01)
    pose = np.array([0.02, -0.02, rng.normal(0.0, 0.08)])
    Z = SENSOR.h(pose, land[rng.permutation(4)[:3]]) + rng.normal(0.0, [0.05, 0.017], size=(3, 2))
    Z = np.vstack([Z, [4.0, 0.5]])  # one clutter reading
    np.testing.assert_array_equal(slam.joint_compatibility(Z, 0.99), _brute_force(slam, Z, 0.99))


def test_joint_nis_matches_dense_h_p_ht():
    rng = np.random.default_rng(7)
    land = rng.uniform([2.0, -3.0], [6.0, 3.0], size=(3, 2))
    slam = _slam(land, heading_var=0.01)
    Z = SENSOR.h(np.array([0.0, 0.0, 0.03]), land)
    pairs = [(0, 2), (1, 0), (2, 1)]
    assert slam._joint_nis(Z, pairs) == pytest.approx(_dense_joint_nis(slam, Z, pairs), rel=1e-6)


def test_jcbb_resolves_a_common_heading_error_that_fools_nearest_neighbour():
    """A well-mapped arc of landmarks at 0, 9, 14 and 30 degrees; the heading has since become uncertain
    (8 degrees) and is off by 6: the readings of the 0 and 14 degree landmarks lie nearest to the 9 and 14
    degree ones, but only the true pairing explains both with one heading error."""
    angles = np.deg2rad([0.0, 9.0, 14.0, 30.0])
    land = 5.0 * np.column_stack([np.cos(angles), np.sin(angles)])
    truth = np.array([0.0, 0.0, np.deg2rad(-6.0)])
    Z = SENSOR.h(truth, land[[0, 2]])
    result = {}
    for method in ("nn", "jcbb"):
        slam = _slam(land)
        slam.predict(Unicycle(), [0.0, 0.0], Q=np.diag([0.0, 0.0, np.deg2rad(8.0) ** 2]))
        result[method] = list(slam.observe_unknown(Z, method=method).slots)
    assert result["jcbb"] == [0, 2]
    assert result["nn"] == [1, 2]


def test_unknown_method_is_an_input_error():
    with pytest.raises(InputError, match="method"):
        _slam([[3.0, 0.0]]).observe_unknown(np.array([[3.0, 0.0]]), method="magic")
