"""LandmarkLocalizer with every drive of locmap.models.drives and range, bearing and range-bearing sensors
feeding one filter: seeded Monte Carlo NEES and NIS against chi-square bounds."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.estimation.gaussian import Gaussian
from locmap.evaluation.consistency import chi2_interval
from locmap.geometry.angles import wrap
from locmap.localization.ekf import LandmarkLocalizer
from locmap.models.drives import Ackermann, DifferentialDrive, Mecanum, OmniThree, Synchro, Tricycle
from locmap.models.sensors import Bearing, Range, RangeBearing

LANDMARKS = np.array([[6.0, 0.0], [6.0, 6.0], [0.0, 7.0], [-5.0, 4.0], [-4.0, -4.0], [3.0, -5.0]])
SENSORS = (  # (sensor, R): each reading event uses all three, on different landmarks
    (Range(), np.array([[0.05**2]])),
    (Bearing(), np.array([[np.radians(2.0) ** 2]])),
    (RangeBearing(), np.diag([0.08, np.radians(3.0)]) ** 2),
)
DRIVES = {  # drive, body increment per step ([ds, dtheta] or holonomic [dx, dy, dtheta]), input noise
    "differential": (DifferentialDrive(0.5), [0.05, 0.02], dict(k_left=1e-3)),
    "ackermann": (Ackermann(2.0, encoder_offset=0.4), [0.05, 0.02], dict(k=1e-3, steering_std=0.01)),
    "tricycle": (Tricycle(1.0), [0.05, 0.02], dict(k=1e-3, steering_std=0.01)),
    "synchro": (Synchro(), [0.05, 0.02], dict(k_drive=1e-3, k_steer=1e-4)),
    "omni": (OmniThree(0.2), [0.04, 0.02, 0.02], dict(k=1e-3)),
    "mecanum": (Mecanum(0.2, 0.15), [0.04, 0.02, 0.02], dict(k=1e-3)),
}
RUNS, STEPS, EVERY = 30, 105, 10


def _run(drive, body, noise, estimator, rng):
    """One seeded run: the errors and covariances at the end, and the NIS of every reading by sensor."""
    u = drive.inverse(np.array(body, dtype=float))
    U = drive.input_noise(u, **noise)
    x = np.array([0.5, -0.3, 0.4])
    P0 = np.diag([0.05, 0.05, 0.02]) ** 2
    filt = LandmarkLocalizer(
        Gaussian(x + rng.multivariate_normal(np.zeros(3), P0), P0),
        np.arange(len(LANDMARKS)),
        LANDMARKS,
        SENSORS[2][1],
        gate=None,
        estimator=estimator,
    )
    for k in range(1, STEPS + 1):
        x = drive.normalize(drive.f(x, rng.multivariate_normal(u, U)))  # the drive moves by the true input
        filt.predict(drive, u, U)  # the filter knows the encoders' reading and its noise
        if k % EVERY == 0:
            for j, (sensor, R) in enumerate(SENSORS):
                lm = (k // EVERY + 2 * j) % len(LANDMARKS)
                z = sensor.h(x, LANDMARKS[lm]) + rng.multivariate_normal(np.zeros(len(R)), R)
                assert filt.observe(lm, z, sensor=sensor, R=R) is True
    filt.record(float(STEPS))
    nis = filt.run().nis.reshape(-1, len(SENSORS))  # one row per reading event, sensors in order
    e = filt.belief.mean - x
    e[2] = wrap(e[2])
    return float(e @ np.linalg.solve(filt.belief.cov, e)), {
        type(s).__name__: nis[:, j] for j, (s, _) in enumerate(SENSORS)
    }


@pytest.mark.parametrize(
    "name, estimator", [(name, "ekf") for name in DRIVES] + [("differential", "ukf"), ("ackermann", "ukf")]
)
def test_every_drive_and_three_sensors_are_consistent(name, estimator):
    rng = np.random.default_rng(11)
    runs = [_run(*DRIVES[name], estimator, rng) for _ in range(RUNS)]
    lo, hi = chi2_interval(3, RUNS, 0.99)
    nees = np.mean([n for n, _ in runs])
    assert lo <= nees <= hi, f"{name}/{estimator}: mean final NEES {nees:.2f} outside [{lo:.2f}, {hi:.2f}]"
    for sensor, R in SENSORS:
        values = np.concatenate([r[type(sensor).__name__] for _, r in runs])
        lo, hi = chi2_interval(len(R), len(values), 0.99)
        assert lo <= values.mean() <= hi, f"{type(sensor).__name__} NIS {values.mean():.2f}"


def test_sensor_and_noise_come_together():
    filt = LandmarkLocalizer(Gaussian(np.zeros(3), np.eye(3)), [1], [[2.0, 0.0]], np.eye(2) * 0.01)
    with pytest.raises(Exception, match="both sensor and R"):
        filt.observe(1, [2.0], sensor=Range())
