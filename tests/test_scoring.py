"""The one scorer (locmap.evaluation.scoring) against closed forms: alignments, kinds, NEES, drift,
landmark maps, GPS fixes and verdicts."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from locmap.data.recording import LandmarkMap
from locmap.data.trajectory import Trajectory
from locmap.evaluation.align import align
from locmap.evaluation.scoring import (
    score,
    score_against_fixes,
    score_landmarks,
    verdicts,
)


def _circle(n=200):
    t = np.linspace(0.0, 20.0, n)
    a = 0.3 * t
    return t, np.column_stack([5 * np.cos(a), 5 * np.sin(a), a + np.pi / 2])


def test_origin_alignment_makes_the_first_poses_coincide_and_keeps_the_drift():
    t, truth = _circle()
    # the estimate: the truth seen from a frame rotated by 0.7 rad and moved, plus a growing x error
    c, s = np.cos(0.7), np.sin(0.7)
    est = truth.copy()
    est[:, :2] = (truth[:, :2] - truth[0, :2]) @ np.array([[c, -s], [s, c]])
    est[:, 2] = truth[:, 2] - 0.7
    drift = 0.01 * np.arange(len(t))
    est_traj = Trajectory.from_planar(t, est)
    truth_traj = Trajectory.from_planar(t, truth)
    # the drift added in the estimate's own frame, rotated back by the origin alignment
    moved = est_traj.xyz.copy()
    moved[:, 0] += drift
    est_traj = Trajectory(t, moved, est_traj.quat)
    s_ = score(est_traj, truth_traj, "pose2", "origin")
    assert s_.metrics["ate_rmse_m"] == pytest.approx(np.sqrt(np.mean(drift**2)), rel=1e-9)
    assert s_.metrics["final_position_error_m"] == pytest.approx(drift[-1], rel=1e-9)
    length = np.sum(np.linalg.norm(np.diff(truth[:, :2], axis=0), axis=1))
    assert s_.metrics["error_per_100m"] == pytest.approx(100 * drift[-1] / length, rel=1e-9)
    assert s_.metrics["heading_rmse_rad"] == pytest.approx(0.0, abs=1e-12)
    assert "nees_mean" not in s_.metrics  # the frames differ: no NEES
    T = np.asarray(s_.metrics["T_truth_estimate"])
    np.testing.assert_allclose(T[:2, :2], [[c, -s], [s, c]], atol=1e-12)


def test_n_to_align_fits_only_the_first_poses():
    t, truth = _circle()
    ref = Trajectory.from_planar(t, truth)
    est_xy = truth.copy()
    est_xy[100:, 0] += 1.0  # the second half is off by 1 m
    est = Trajectory.from_planar(t, est_xy)
    aligned, al = align(ref, est, "se2", n_to_align=100)
    np.testing.assert_allclose(al.R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(aligned.xyz[100:, 0] - ref.xyz[100:, 0], 1.0, atol=1e-12)


def test_position3_scores_split_horizontal_and_vertical():
    t = np.arange(10.0)
    truth = Trajectory(t, np.column_stack([t, 2 * t, np.full(10, 30.0)]), np.tile([1.0, 0, 0, 0], (10, 1)))
    est = Trajectory(t, truth.xyz + [3.0, 4.0, -2.0], truth.quat)
    m = score(est, truth, "position3").metrics
    assert m["horizontal_rmse_m"] == pytest.approx(5.0)
    assert m["vertical_rmse_m"] == pytest.approx(2.0) and m["vertical_mean_m"] == pytest.approx(-2.0)
    assert m["ate_rmse_m"] == pytest.approx(np.sqrt(29.0))
    # a planar position ignores the height of the truth
    m2 = score(est, truth, "position2").metrics
    assert m2["ate_rmse_m"] == pytest.approx(5.0) and "vertical_rmse_m" not in m2


def test_pose3_nees_of_a_known_tangent_error_and_rotation_rmse():
    t = np.arange(5.0)
    rot = Rotation.from_rotvec(np.column_stack([0.1 * t, 0 * t, 0.2 * t]))
    truth = Trajectory(t, np.column_stack([t, t, t]), rot.as_quat(scalar_first=True))
    phi = np.array([0.0, 0.02, 0.0])  # the estimate's rotation R_true Exp(phi), position off by 0.1 in z
    est_rot = rot * Rotation.from_rotvec(phi)
    est = Trajectory(t, truth.xyz + [0.0, 0.0, 0.1], est_rot.as_quat(scalar_first=True))
    cov = np.tile(np.diag([0.01, 0.01, 0.01, 1e-4, 1e-4, 1e-4]), (5, 1, 1))
    m = score(est, truth, "pose3", cov=cov).metrics
    assert m["rotation_rmse_rad"] == pytest.approx(0.02, rel=1e-9)
    assert m["nees_mean"] == pytest.approx(0.1**2 / 0.01 + 0.02**2 / 1e-4, rel=1e-9)
    assert m["nees_dof"] == 6
    assert m["three_sigma_coverage"] == 1.0  # 1 sigma in z and 2 sigma in ry


def test_consistent_errors_get_a_consistent_verdict_and_overconfidence_is_named():
    rng = np.random.default_rng(4)
    t, truth = _circle(3000)
    P = np.diag([0.04, 0.09, 0.01])
    err = rng.multivariate_normal(np.zeros(3), P, size=len(t))
    est = Trajectory.from_planar(t, truth + err)
    ref = Trajectory.from_planar(t, truth)
    m = score(est, ref, "pose2", cov=np.tile(P, (len(t), 1, 1))).metrics
    v = verdicts(m, rng.chisquare(2, 2000), 2)
    assert v["nees"].startswith("consistent") and v["nis"].startswith("consistent")
    m_over = score(est, ref, "pose2", cov=np.tile(P / 4, (len(t), 1, 1))).metrics
    assert verdicts(m_over)["nees"].startswith("overconfident")
    assert verdicts(m_over)["three_sigma"].startswith("too few")
    assert verdicts(m, 4 * rng.chisquare(2, 2000))["nis"].startswith("innovations too large")
    lo, hi = m["nees_band_95"]
    assert (lo, hi) == pytest.approx(tuple(chi2.ppf([0.025, 0.975], 3 * len(t)) / len(t)))


def test_landmark_map_is_scored_after_its_se2_fit():
    surveyed = LandmarkMap(np.arange(6), np.array([[0, 0], [4, 0], [4, 3], [0, 3], [2, 5], [1, 1.0]]))
    c, s = np.cos(1.1), np.sin(1.1)
    xy = surveyed.xy @ np.array([[c, -s], [s, c]]).T + [7.0, -2.0]
    xy[5] += [0.3, 0.0]  # one landmark off by 30 cm
    est = LandmarkMap(np.array([5, 4, 3, 2, 1, 0, 99]), np.vstack([xy[::-1], [[50.0, 50.0]]]))
    m = score_landmarks(est, surveyed)
    assert m["landmarks_scored"] == 6  # id 99 is not surveyed
    # the least-squares fit spreads the 30 cm error: residuals of the fit, not the raw offset
    assert 0.0 < m["landmark_rmse_m"] < 0.3 / np.sqrt(6) + 1e-9
    assert max(m["landmark_errors_m"], key=m["landmark_errors_m"].get) == "5"


def test_gps_fixes_drop_outliers_and_odometry_fits_the_first_metres():
    t = np.linspace(0.0, 100.0, 1001)
    xy = np.column_stack([t, 0.1 * t])
    fix_t = t[::10]
    fixes = xy[::10] @ np.array([[0.0, -1.0], [1.0, 0.0]]).T + [100.0, 50.0]
    fixes[30] += [25.0, 0.0]  # one fix 25 m off
    m, series = score_against_fixes(t, xy, fix_t, fixes, outlier_m=10.0)
    assert m["gnss_fixes_dropped"] == 1 and m["gnss_rmse_m"] < 1e-9
    m2, _ = score_against_fixes(t, xy, fix_t, fixes, align_distance_m=20.0)
    assert m2["gnss_fixes_dropped"] == 0 and m2["gnss_rmse_m"] > 1.0  # the outlier stays: it is drift
