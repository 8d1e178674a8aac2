"""FastSLAM 1.0 and 2.0: landmark EKFs against EKF-SLAM, copy-on-write maps, simulated runs."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.sim import LandmarkSensorConfig, demo_scenario
from locmap.errors import InputError
from locmap.geometry.angles import wrap
from locmap.models.drives import DifferentialDrive
from locmap.models.motion import Unicycle
from locmap.models.sensors import RangeBearing
from locmap.pipelines.odometry import walk
from locmap.slam.ekf_slam import EkfSlam
from locmap.slam.fastslam import FastSlam

SENSOR = RangeBearing(offset=np.array([0.2, 0.1, 0.0]))
R = np.diag([0.1**2, np.deg2rad(3.0) ** 2])
LAND = np.array([[3.0, 1.0], [5.0, -2.0], [1.0, 4.0]])


@pytest.mark.parametrize("version", [1, 2])
def test_landmark_filters_equal_ekf_slam_with_a_known_path(version):
    """With a noise-free path, EKF-SLAM's landmarks decouple: each is the particle's 2x2 EKF."""
    rng = np.random.default_rng(0)
    ekf = EkfSlam([0.0, 0.0, 0.1], np.zeros((3, 3)), SENSOR, R)
    fs = FastSlam(np.array([[0.0, 0.0, 0.1]] * 4), SENSOR, R, version=version)
    x = np.array([0.0, 0.0, 0.1])
    zero = np.zeros((2, 2))
    for _ in range(12):
        u = np.array([0.3, 0.05])
        x = Unicycle().f(x, u)
        ekf.predict(Unicycle(), u, zero)
        fs.predict(Unicycle(), u, zero, rng)
        Z = SENSOR.h(x, LAND) + rng.normal(0.0, [0.1, 0.05], size=(3, 2))
        ekf.observe_known([7, 8, 9], Z)
        fs.observe_known([7, 8, 9], Z, rng)
    slots, mu, cov = fs.best_map()
    np.testing.assert_allclose(mu, ekf.landmarks, atol=1e-9)
    np.testing.assert_allclose(cov, ekf.landmark_covs, atol=1e-12)
    np.testing.assert_allclose(fs.poses, np.tile(x, (4, 1)), atol=1e-5)


def test_resampling_shares_maps_and_updates_copy_on_write():
    rng = np.random.default_rng(1)
    fs = FastSlam(np.zeros((6, 3)), SENSOR, R, version=1, resample_threshold=1.0)
    fs.observe_known([1, 2, 3], SENSOR.h(np.zeros(3), LAND), rng)
    fs.log_w[:] = [0.0, -50.0, -50.0, -50.0, -50.0, -50.0]  # particle 0 carries the weight
    before = fs.pool.size
    assert fs.resample(rng)
    assert fs.pool.size == before  # resampling copied index rows, not landmark filters
    assert np.all(fs.table[:, :3] == fs.table[0, :3])
    shared = fs.table[1, :3].copy()
    mean_before = fs.pool.mean[shared].copy()
    fs.poses[0] += [0.05, 0.0, 0.0]
    fs._correct(np.array([0]), np.array([1]), SENSOR.h(np.zeros(3), LAND[1]), fs.poses, fs.motion_cov)
    assert fs.table[0, 1] != shared[1] and np.array_equal(fs.table[1, :3], shared)
    np.testing.assert_array_equal(fs.pool.mean[shared], mean_before)
    assert fs.pool.size == before + 1


def _run(version, seed, duration, particles, unknown=False):
    sensor = LandmarkSensorConfig(rate=5.0, max_range=8.0, fov=np.pi)
    rec = demo_scenario(seed=seed, duration=duration, sensors=(sensor,))
    meta = rec.metadata
    drive = DifferentialDrive(meta["wheel_base"])
    Rs = np.array(meta["sensors"]["landmarks"]["R"])
    gt = rec.groundtruth
    rng = np.random.default_rng(seed)
    fs = FastSlam(np.tile(gt.planar[0], (particles, 1)), RangeBearing(), Rs, version=version)
    stream = rec["landmarks"]
    err, ess = [], []
    for step in walk(rec, "wheels", ("landmarks",)):
        if step.u is not None:
            fs.predict(drive, step.u, drive.input_noise(step.u, k_left=meta["k_left"]), rng)
            continue
        row = stream.row(step.index)
        Z = np.column_stack([row["range"], row["bearing"]])
        if unknown:
            fs.observe_unknown(Z, rng)
        else:
            fs.observe_known(row["id"], Z, rng)
        ess.append(fs.ess)
        fs.resample(rng)
        mean, _ = fs.estimate()
        e = mean - gt.interpolate(np.array([step.t])).planar[0]
        err.append([np.hypot(e[0], e[1]), wrap(e[2])])
    return np.array(err), np.array(ess), fs, rec


@pytest.mark.parametrize("version", [1, 2])
def test_simulated_run_known_association(version):
    err, _, fs, rec = _run(version, 4, 40.0, 40)
    assert np.sqrt(np.mean(err[:, 0] ** 2)) < 0.3
    assert np.sqrt(np.mean(err[:, 1] ** 2)) < 0.05
    slots, mu, _ = fs.best_map()
    label = {v: k for k, v in fs.labels.items()}
    truth = rec.landmarks.xy[rec.landmarks.index([label[s] for s in slots])]
    assert np.sqrt(np.mean(np.sum((mu - truth) ** 2, axis=1))) < 0.3


def test_fastslam2_proposal_keeps_more_effective_particles():
    ess1 = _run(1, 5, 30.0, 40)[1]
    ess2 = _run(2, 5, 30.0, 40)[1]
    assert np.mean(ess2) > 1.2 * np.mean(ess1)


def test_unknown_association_per_particle():
    err, _, fs, rec = _run(2, 6, 30.0, 20, unknown=True)
    assert np.sqrt(np.mean(err[:, 0] ** 2)) < 0.3
    _, mu, _ = fs.best_map()
    d = np.linalg.norm(mu[:, None] - rec.landmarks.xy[None], axis=-1)
    seen = np.unique(rec["landmarks"]["true_id"])
    assert np.all(d[:, rec.landmarks.index(seen)].min(axis=0) < 0.4)
    assert len(mu) <= len(seen) + 2


def test_bad_arguments():
    with pytest.raises(InputError, match="version"):
        FastSlam(np.zeros((3, 3)), SENSOR, R, version=3)
    with pytest.raises(InputError, match="poses"):
        FastSlam(np.zeros((3, 2)), SENSOR, R)
    with pytest.raises(InputError, match="resample_threshold"):
        FastSlam(np.zeros((3, 3)), SENSOR, R, resample_threshold=0.0)
