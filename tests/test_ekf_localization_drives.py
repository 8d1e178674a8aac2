"""ekf-localization on a car's and a tricycle's speed-and-steering odometry: simulated recordings whose truth
moves exactly by the drive model, Monte Carlo NEES of the final pose inside the 99% chi-square bound; the
wheels stream of the simulator through the differential drive as well."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from locmap.data.recording import Recording, Stream
from locmap.data.sim import LandmarkSensorConfig, RobotConfig, default_world, simulate
from locmap.errors import SettingsError
from locmap.evaluation.consistency import chi2_interval
from locmap.geometry.angles import wrap
from locmap.models.drives import Ackermann, DifferentialDrive, Tricycle
from locmap.pipelines import ekf_localization, ukf_localization

CAR = {"L": 0.3, "H": 0.1}
K_SPEED, STEERING_STD = 1e-3, 0.01
SENSOR = LandmarkSensorConfig(rate=5.0, max_range=8.0, fov=math.pi)
SETTINGS = {
    "init": "truth",
    "calibrate": False,
    "gate": 1.0,
    "relocalize_after": 0,
    "range_std": SENSOR.std[0],
    "bearing_std": SENSOR.std[1],
    "k_speed": K_SPEED,
    "steering_std": STEERING_STD,
}
RUNS, DURATION = 16, 30.0


def steered_recording(drive, name: str, seed: int) -> Recording:
    """The simulator's path and landmark readings, with the odometry a steered drive would log on that path:
    the true input of each step from the truth's arc (ds, dtheta) by ``drive.inverse``, read with the drive's
    input noise, logged as speed and steering held over the step (a last record ends the motion)."""
    rng = np.random.default_rng(seed)
    robot = RobotConfig(waypoints=np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]]))
    rec = simulate(default_world(rng), robot, [SENSOR], DURATION, rng)
    truth = rec.groundtruth.planar
    t = rec.groundtruth.t
    d = truth[1:, :2] - truth[:-1, :2]
    dth = wrap(np.diff(truth[:, 2]))
    ds = np.hypot(d[:, 0], d[:, 1]) / np.sinc(0.5 * dth / np.pi)  # the arc's length from its chord
    u_true = drive.inverse(np.column_stack([ds, dth]))
    U = drive.input_noise(u_true, K_SPEED, STEERING_STD)
    u = u_true + np.einsum("nij,nj->ni", np.linalg.cholesky(U), rng.standard_normal(u_true.shape))
    dt = np.diff(t)
    odometry = Stream(t, {"speed": np.append(u[:, 0] / dt, 0.0), "steering": np.append(u[:, 1], 0.0)})
    meta = {**rec.metadata, "drive": name, "car": CAR}
    return replace(rec, streams={"speed_steering": odometry, "landmarks": rec["landmarks"]}, metadata=meta)


def _final_nees(rec: Recording, **settings) -> tuple[float, dict]:
    p = ekf_localization.PIPELINE
    res = p.run(rec, p.resolve({**SETTINGS, **settings}), np.random.default_rng(0), lambda it, **k: it)
    e = res.mean[-1] - rec.groundtruth.interpolate(res.t[-1:]).planar[0]
    e[2] = wrap(e[2])
    return float(e @ np.linalg.solve(res.cov[-1], e)), res.counters


@pytest.mark.parametrize(
    "name, drive", [("ackermann", Ackermann(CAR["L"], CAR["H"])), ("tricycle", Tricycle(0.3))]
)
def test_steered_drives_are_consistent(name, drive):
    runs = [_final_nees(steered_recording(drive, name, seed)) for seed in range(RUNS)]
    counters = runs[0][1]
    assert counters["odometry"] == "speed_steering" and counters["drive"] == name
    assert counters["used"] > 100 and counters["gated_out"] == 0
    lo, hi = chi2_interval(3, RUNS, 0.99)
    nees = np.mean([n for n, _ in runs])
    assert lo <= nees <= hi, f"{name}: mean final NEES {nees:.2f} outside [{lo:.2f}, {hi:.2f}]"


def test_too_small_input_noise_is_inconsistent():
    """The bound is not loose: told input noise stds 10x too small, the filter is overconfident."""
    drive = Ackermann(CAR["L"], CAR["H"])
    wrong = {"steering_std": STEERING_STD / 10, "k_speed": K_SPEED / 100}  # k is a variance per metre
    runs = [_final_nees(steered_recording(drive, "ackermann", s), **wrong)[0] for s in range(6)]
    assert np.mean(runs) > chi2_interval(3, 6, 0.99)[1]


def test_wheels_stream_runs_through_the_differential_drive():
    rec = simulate(
        default_world(np.random.default_rng(5)), RobotConfig(), [SENSOR], 20.0, np.random.default_rng(5)
    )
    nees, counters = _final_nees(rec, odometry="wheels", k_wheel=1e-4)
    assert counters["drive"] == "differential" and nees < chi2_interval(3, 1, 0.999)[1]
    with pytest.raises(SettingsError, match="velocity commands"):
        ukf_localization.PIPELINE.run(
            rec,
            ukf_localization.PIPELINE.resolve({**SETTINGS, "odometry": "wheels"}),
            None,
            lambda it, **k: it,
        )


def test_first_wheel_increment_moves_the_robot():
    """The first increment (stamped one step after the start) is the travel since the recording began: the
    estimate there is the drive model applied to the start pose, to rounding (no reading falls at 0.1 s)."""
    rng = np.random.default_rng(7)
    rec = simulate(default_world(rng), RobotConfig(), [SENSOR], 2.0, rng)
    p = ekf_localization.PIPELINE
    res = p.run(rec, p.resolve({**SETTINGS, "odometry": "wheels"}), None, lambda it, **k: it)
    wheels = rec["wheels"]
    k = int(np.flatnonzero(np.isclose(res.t, wheels.t[0]))[-1])
    start = rec.groundtruth.planar[0]
    moved = DifferentialDrive(RobotConfig().wheel_base).f(start, [wheels["left"][0], wheels["right"][0]])
    assert np.allclose(res.mean[k, :3], moved, atol=1e-9)
    assert np.linalg.norm(moved[:2] - start[:2]) > 0.01  # the step is a real motion
