"""FastSLAM's per-particle removal of spurious landmarks: hit/miss counts inside the field of view."""

from __future__ import annotations

import numpy as np

from locmap.data.sim import LandmarkSensorConfig, demo_scenario
from locmap.models.drives import DifferentialDrive
from locmap.models.motion import Unicycle
from locmap.models.sensors import RangeBearing
from locmap.pipelines.odometry import walk
from locmap.slam.fastslam import FastSlam

SENSOR = RangeBearing()
R = np.diag([0.1**2, np.deg2rad(2.0) ** 2])
STILL = np.zeros((2, 2))


def _scan(fs, Z, rng, **kw):
    return fs.observe_unknown(np.asarray(Z, dtype=float), rng, max_range=8.0, fov=np.pi, **kw)


def test_missed_tentative_landmark_is_removed_and_its_slot_reused():
    """A one-off reading ahead is missed by the next scans and dropped after max_misses; a landmark seen
    every scan is kept, and one behind the robot (outside the field of view) collects no misses."""
    rng = np.random.default_rng(0)
    fs = FastSlam(np.zeros((5, 3)), SENSOR, R, version=1)
    real, ghost = SENSOR.h(np.zeros(3), np.array([[4.0, 1.0], [3.0, -2.0]]))
    assert _scan(fs, [real, ghost], rng, max_misses=3) == (0, 10, 0)
    for k in range(3):
        matched, started, removed = _scan(fs, [real], rng, max_misses=3)
        assert (matched, started) == (5, 0)
        assert removed == (5 if k == 2 else 0)
        assert np.all(fs.misses[:, 1] == k + 1)
    slots, mu, _ = fs.best_map()
    np.testing.assert_array_equal(slots, [0])
    np.testing.assert_allclose(mu[0], [4.0, 1.0], atol=1e-9)
    behind = SENSOR.h(np.zeros(3), np.array([-4.0, 0.5]))
    _scan(fs, [real, behind], rng)  # starts in the freed slot 1
    assert np.all(fs.table[:, 1] >= 0) and np.all(fs.count == 2)
    fs.predict(Unicycle(), np.array([0.0, np.pi]), STILL, rng)  # turn round: slot 0 behind, slot 1 ahead
    _scan(fs, [SENSOR.h(fs.poses[0], np.array([-4.0, 0.5]))], rng)
    assert np.all(fs.misses[:, 0] == 0)  # behind the sensor: not a miss
    assert np.all(fs.hits[:, 0] == 5) and np.all(fs.hits[:, 1] == 2)


def test_patience_removes_a_landmark_that_stays_tentative():
    rng = np.random.default_rng(1)
    fs = FastSlam(np.zeros((3, 3)), SENSOR, R, version=2)
    far = SENSOR.h(np.zeros(3), np.array([[20.0, 0.0]]))  # beyond max_range after its start: never missed
    _scan(fs, far, rng, patience=4)
    removed = [_scan(fs, [], rng, patience=4)[2] for _ in range(4)]
    assert removed == [0, 0, 0, 3]
    assert len(fs.best_map()[0]) == 0


def _clutter_run(prune: bool, seed: int = 3):
    """FastSLAM 2.0, unknown association, on the demo loop with 1.5 clutter readings per scan."""
    sensor = LandmarkSensorConfig(rate=5.0, max_range=8.0, fov=np.pi, clutter_rate=1.5, report_ids=False)
    rec = demo_scenario(seed=seed, duration=40.0, sensors=(sensor,))
    meta = rec.metadata
    drive = DifferentialDrive(meta["wheel_base"])
    rng = np.random.default_rng(seed)
    fs = FastSlam(np.tile(rec.groundtruth.planar[0], (20, 1)), SENSOR, sensor.R, version=2)
    stream = rec["landmarks"]
    confirm = 4 if prune else 0  # confirm=0: nothing is tentative, nothing removed
    for step in walk(rec, "wheels", ("landmarks",)):
        if step.u is not None:
            fs.predict(drive, step.u, drive.input_noise(step.u, k_left=meta["k_left"]), rng)
            continue
        row = stream.row(step.index)
        Z = np.column_stack([row["range"], row["bearing"]])
        _scan(fs, Z, rng, confirm=confirm, max_misses=3, patience=15)
        fs.resample(rng)
    return fs, rec


def test_clutter_is_pruned_and_the_true_landmarks_stay():
    fs, rec = _clutter_run(True)
    _, mu, _ = fs.best_map(confirm=4)
    truth = rec.landmarks.xy[:, :2]
    d = np.linalg.norm(mu[:, None] - truth[None], axis=-1)
    seen = rec.landmarks.index(np.unique(rec["landmarks"]["true_id"][rec["landmarks"]["true_id"] >= 0]))
    assert np.all(d.min(axis=1) < 0.5)  # every confirmed landmark is a real one
    assert np.all(d[:, seen].min(axis=0) < 0.5)  # every real landmark seen is mapped
    p = int(np.argmax(fs.log_w))
    tentative = np.count_nonzero(fs.table[p, : fs.count[p]] >= 0) - len(mu)
    assert tentative <= 1.5 * 15  # at most the clutter of the last ``patience`` scans is still held
    unpruned, _ = _clutter_run(False)
    _, mu0, _ = unpruned.best_map()
    spurious = np.count_nonzero(np.linalg.norm(mu0[:, None] - truth[None], axis=-1).min(axis=1) > 0.5)
    assert spurious > 4 * max(tentative, 10)  # without pruning the clutter stays in the map
