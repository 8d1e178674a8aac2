"""EKF-SLAM consistency and convergence: a linear model (NEES, Dissanayake et al. 2001) and short simulated
runs of the nonlinear one, with known and unknown data association."""

from __future__ import annotations

import numpy as np

from locmap.data.sim import LandmarkSensorConfig, demo_scenario
from locmap.evaluation.consistency import chi2_interval
from locmap.geometry.angles import wrap
from locmap.models.drives import DifferentialDrive
from locmap.models.sensors import RangeBearing
from locmap.pipelines.odometry import walk
from locmap.slam.ekf_slam import EkfSlam


class RelativePosition:
    """Linear sensor: z = l - p (world-aligned), so EKF-SLAM is the exact Kalman filter."""

    def h(self, x, landmark):
        return np.asarray(landmark) - np.asarray(x)[..., :2]

    def jacobians(self, x, landmark):
        shape = np.broadcast_shapes(np.shape(x)[:-1], np.shape(landmark)[:-1])
        H_x = np.zeros(shape + (2, 3))
        H_x[..., 0, 0] = H_x[..., 1, 1] = -1.0
        return H_x, np.broadcast_to(np.eye(2), shape + (2, 2))

    def residual(self, z, zhat):
        return np.asarray(z) - np.asarray(zhat)

    def inverse(self, x, z):
        return np.asarray(x)[..., :2] + z

    def inverse_jacobians(self, x, z):
        return np.eye(2, 3), np.eye(2)


class Shift:
    """Linear motion: p += u, heading constant."""

    def f(self, x, u):
        return np.asarray(x) + np.r_[u, 0.0]

    def jacobians(self, x, u):
        return np.eye(3), np.eye(3, 2)


LAND = np.array([[2.0, 1.0], [-1.0, 3.0], [4.0, -2.0], [0.5, -3.0]])
P0 = np.diag([0.3**2, 0.2**2, 0.0])
U = np.diag([0.05**2, 0.05**2])
RL = np.diag([0.1**2, 0.1**2])


def _linear_run(rng, steps):
    """One run: truth and filter, returning per-step errors and covariances over [x, y, landmarks]."""
    truth = rng.multivariate_normal(np.zeros(3), P0)
    slam = EkfSlam(np.zeros(3), P0, RelativePosition(), RL)
    keep = np.r_[0, 1, 3 : 3 + 2 * len(LAND)]
    nees = []
    for k in range(steps):
        u = np.array([0.1 * np.cos(0.2 * k), 0.1 * np.sin(0.2 * k)])
        truth = truth + np.r_[u + rng.multivariate_normal(np.zeros(2), U), 0.0]
        slam.predict(Shift(), u, U)
        Z = LAND - truth[:2] + rng.multivariate_normal(np.zeros(2), RL, size=len(LAND))
        slam.observe_known(np.arange(len(LAND)), Z)
        e = (slam.mean - np.r_[truth, LAND.ravel()])[keep]
        P = slam.cov[np.ix_(keep, keep)]
        nees.append(e @ np.linalg.solve(P, e))
    return np.array(nees), slam


def test_linear_slam_nees_inside_the_95_percent_band():
    rng = np.random.default_rng(10)
    runs, steps, dof = 40, 30, 2 + 2 * len(LAND)
    nees = np.array([_linear_run(rng, steps)[0] for _ in range(runs)]).mean(axis=0)
    lo, hi = chi2_interval(dof, runs, 0.95)
    assert np.mean((nees >= lo) & (nees <= hi)) >= 0.85
    total_lo, total_hi = chi2_interval(dof, runs * steps, 0.999)
    assert total_lo <= nees.mean() <= total_hi


def test_dissanayake_convergence_on_the_linear_model():
    """Map covariance non-increasing, relative positions only improving, limit the initial pose covariance."""
    slam = EkfSlam(np.zeros(3), P0, RelativePosition(), RL)
    rng = np.random.default_rng(11)
    truth = np.zeros(3)
    previous = None
    m = len(LAND)
    D = np.kron(np.eye(m)[:-1] - np.eye(m, k=1)[:-1], np.eye(2))  # differences l_i - l_{i+1}
    for k in range(400):
        u = np.array([0.05 * np.cos(0.1 * k), 0.05 * np.sin(0.1 * k)])
        truth = truth + np.r_[u, 0.0]
        slam.predict(Shift(), u, U)
        slam.observe_known(np.arange(m), LAND - truth[:2] + 0.1 * rng.standard_normal((m, 2)))
        Pmm = slam.cov[3:, 3:].copy()
        if previous is not None:
            assert np.linalg.eigvalsh(previous - Pmm).min() >= -1e-12
            assert np.linalg.eigvalsh(D @ (previous - Pmm) @ D.T).min() >= -1e-12
        previous = Pmm
        for C in slam.landmark_covs:
            assert np.linalg.eigvalsh(C - P0[:2, :2]).min() >= -1e-12
    for C in slam.landmark_covs:
        np.testing.assert_allclose(C, P0[:2, :2], atol=0.05 * P0[0, 0])
    rel = D @ previous @ D.T
    assert np.max(np.abs(rel)) < 0.02 * np.max(np.abs(previous))


def _sim_run(seed, duration, hide_ids, clutter=0.0):
    sensor = LandmarkSensorConfig(rate=5.0, max_range=8.0, fov=np.pi, clutter_rate=clutter)
    rec = demo_scenario(seed=seed, duration=duration, sensors=(sensor,))
    meta = rec.metadata
    drive = DifferentialDrive(meta["wheel_base"])
    R = np.array(meta["sensors"]["landmarks"]["R"])
    gt = rec.groundtruth
    slam = EkfSlam(gt.planar[0], np.diag([1e-6, 1e-6, 1e-8]), RangeBearing(), R)
    stream = rec["landmarks"]
    nees = []
    for step in walk(rec, "wheels", ("landmarks",)):
        if step.u is not None:
            slam.predict(drive, step.u, drive.input_noise(step.u, k_left=meta["k_left"]))
            continue
        row = stream.row(step.index)
        Z = np.column_stack([row["range"], row["bearing"]])
        if hide_ids:
            slam.observe_unknown(Z, gate=0.99, new_gate=0.9999, max_range=8.0, fov=np.pi)
        else:
            slam.observe_known(row["id"], Z)
        e = slam.pose - gt.interpolate(np.array([step.t])).planar[0]
        e[2] = wrap(e[2])
        nees.append(e @ np.linalg.solve(slam.pose_cov, e))
    return np.array(nees), slam, rec


def test_known_association_pose_nees_on_short_simulated_runs():
    runs = 16
    series = [_sim_run(seed, 20.0, hide_ids=False)[0] for seed in range(runs)]
    n = min(len(s) for s in series)
    nees = np.mean([s[:n] for s in series], axis=0)
    lo, hi = chi2_interval(3, runs, 0.95)
    assert np.mean((nees >= lo) & (nees <= hi)) >= 0.8


def test_unknown_association_recovers_the_map_under_clutter():
    nees, slam, rec = _sim_run(3, 60.0, hide_ids=True, clutter=0.5)
    true = rec.landmarks.xy
    est = slam.landmarks
    d = np.linalg.norm(est[:, None, :] - true[None, :, :], axis=-1)
    seen = np.unique(rec["landmarks"]["true_id"])
    seen = seen[seen > 0]
    # every landmark seen has one estimate within 0.5 m, and no more than a few spurious ones survive
    assert np.all(d[:, rec.landmarks.index(seen)].min(axis=0) < 0.5)
    confirmed = slam.hits >= 3
    assert np.count_nonzero(confirmed & (d.min(axis=1) > 0.5)) <= 2
    assert slam.size <= len(seen) + 3  # stale tentative landmarks are pruned
    assert np.mean(nees) < 3 * 3
