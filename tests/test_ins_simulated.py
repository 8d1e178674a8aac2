"""The ``gnss-ins`` pipeline on simulated IMU + GNSS recordings with the IMU mounted as the rover's: its pose3
Result (the attitude covariance converted to the right perturbation of the vehicle's rotation) is consistent
by Monte Carlo NEES, scored by the runner's scorer against the simulated truth; and the scorer's outage errors
against their closed form."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.recording import Recording, Stream
from locmap.data.trajectory import Trajectory
from locmap.evaluation.consistency import chi2_interval
from locmap.evaluation.scoring import outage_errors, score
from locmap.geometry import so3
from locmap.inertial import NavFrame
from locmap.inertial.calibration import forward_from_rest
from locmap.inertial.simulate import FigureEight, simulate_run
from locmap.pipelines.registry import get
from locmap.pipelines.runner import score_result

ORIGIN = (np.radians(45.5), np.radians(-73.4), 25.0)
FRAME = NavFrame(*ORIGIN, earth_rate=False)
PATH = FigureEight(c=0.0, roll=0.0)  # level at the start, so the static window levels the vehicle exactly
RATE, STATIC_S, GNSS_STD = 100.0, 2.0, 0.5
MOUNT = np.array(
    [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
)  # R_bv: forward, left, up in IMU axes
NOISE = {"accel_noise": 0.01, "gyro_noise": 1e-3, "accel_bias_walk": 1e-4, "gyro_bias_walk": 1e-5}


def simulated_recording(seed: int, duration: float = 60.0) -> Recording:
    """The figure-eight with ``STATIC_S`` seconds standing at its start pose first: IMU (200 Hz readings of
    the rest, one sample that takes the vehicle to its initial speed, then the drive) and 1 Hz GNSS."""
    rng = np.random.default_rng(seed)
    sim = simulate_run(
        PATH, FRAME, duration, rng, rate=RATE, accel_noise=NOISE["accel_noise"],
        gyro_noise=NOISE["gyro_noise"], accel_bias=0.05, gyro_bias=1e-3, gnss_std=GNSS_STD,
    )  # fmt: skip
    dt = 1.0 / RATE
    n = int(STATIC_S * RATE)
    p0, v0, _ = PATH.position(np.zeros(1))
    R0 = PATH.attitude(np.zeros(1))[0]
    rest = R0.T @ -FRAME.gravity(p0[0])
    accel = np.tile(rest, (n, 1)) + sim.ba + NOISE["accel_noise"] / np.sqrt(dt) * rng.standard_normal((n, 3))
    accel[-1] += R0.T @ v0[0] / dt  # the last rest sample reaches the initial velocity
    gyro = sim.bg + NOISE["gyro_noise"] / np.sqrt(dt) * rng.standard_normal((n, 3))
    t_rest = dt * np.arange(1, n + 1) - STATIC_S
    t = np.concatenate([t_rest, sim.t]) + STATIC_S
    # the IMU is mounted as the rover's: upside down, its -y axis forward (readings in IMU axes: R_bv x_v)
    accel, gyro = np.vstack([accel, sim.accel]) @ MOUNT.T, np.vstack([gyro, sim.gyro]) @ MOUNT.T
    imu = Stream(t, {"accel": accel, "gyro": gyro})
    g_rest = np.arange(0.0, STATIC_S, 1.0)
    g_t = np.concatenate([g_rest, sim.gnss_t + STATIC_S])
    g_xyz = np.vstack([p0 + GNSS_STD * rng.standard_normal((len(g_rest), 3)), sim.gnss_p])
    truth_t = np.concatenate([[t_rest[-1] + STATIC_S], sim.t + STATIC_S])
    truth = Trajectory(truth_t, np.vstack([p0, sim.p]), so3.matrix_to_quat(np.concatenate([R0[None], sim.R])))
    return Recording(
        "figure-eight",
        {"imu": imu, "gnss": Stream(g_t, {"xyz": g_xyz})},
        groundtruth=truth,
        metadata={"enu_origin": ORIGIN, "imu_clock": "the simulation's"},
    )


SETTINGS = {
    **NOISE,
    "static_s": STATIC_S - 0.5,  # inside the rest, before the sample that starts the drive
    "forward_axis": [0.0, -1.0, 0.0],
    "gnss_std": [GNSS_STD] * 3,
    "nhc_vertical": True,
}


def test_monte_carlo_pose_nees_of_the_pipeline_inside_its_chi_square_band():
    p = get("gnss-ins")
    runs, nees = 6, []
    for seed in range(runs):
        rec = simulated_recording(seed)
        result = p.run(rec, p.resolve(SETTINGS), None, lambda it, **k: it)
        assert (
            result.kind == "pose3"
            and result.frame == "enu"
            and result.extra_metrics["imu_clock_offset_s"] == 0
        )
        R_bv = np.asarray(result.extra_metrics["mounting_R_body_vehicle"])
        # the mounting found from the static window is the simulated one but for the tilt of the accelerometer
        # bias levelled with gravity (0.05 m/s^2 per axis, two horizontal: under 4 sigma, 0.28 m/s^2, 1.7 deg)
        assert np.linalg.norm(so3.log(R_bv @ MOUNT.T)) < 4 * 0.05 * np.sqrt(2) / 9.8
        gt = rec.groundtruth
        truth = Trajectory(gt.t, gt.xyz, so3.matrix_to_quat(so3.quat_to_matrix(gt.quat) @ MOUNT.T @ R_bv))
        scores = score_result(result, truth)
        at = np.isin(np.round(scores.series["t"], 6), np.round(rec["gnss"].t, 6)) & (
            scores.series["t"] > 10.0
        )
        nees.append(scores.series["nees"][at])
    nees = np.array(nees)
    lo, hi = chi2_interval(6, runs, 0.99)
    inside = np.mean((nees.mean(0) >= lo) & (nees.mean(0) <= hi))
    # per GNSS epoch the 6-run average NEES of x y z rx ry rz lies in its 99% band at most epochs
    assert inside >= 0.85, (inside, nees.mean())
    lo_all, hi_all = chi2_interval(6, nees.size, 0.99)
    assert 0.8 * lo_all <= nees.mean() <= 1.2 * hi_all, nees.mean()


def test_outage_errors_against_the_closed_form():
    # horizontal error 0 outside [20, 50] s and growing as 0.3 (t - 20) m along a 3-4-5 direction inside it;
    # the vertical error (a constant 7 m) does not count
    t = np.linspace(0.0, 100.0, 1001)
    grow = np.clip(t - 20.0, 0.0, None) * ((t >= 20.0) & (t <= 50.0))
    delta = np.column_stack([0.6 * 0.3 * grow, 0.8 * 0.3 * grow, np.full_like(t, 7.0)])
    (w,) = outage_errors(t, delta, [[20.0, 50.0]])
    assert w["end_error_m"] == pytest.approx(9.0) and w["max_error_m"] == pytest.approx(9.0)
    assert w["start_error_m"] == pytest.approx(0.0) and w["duration_s"] == 30.0
    (mid,) = outage_errors(t, delta, [[20.0, 35.05]])  # an end between epochs: interpolated
    assert mid["end_error_m"] == pytest.approx(0.3 * 15.05, rel=1e-9)
    # through score(): an estimate displaced the same way against a truth at rest
    truth = Trajectory(t, np.zeros((len(t), 3)), np.tile([1.0, 0, 0, 0], (len(t), 1)))
    est = Trajectory(t, delta, truth.quat)
    (s,) = score(est, truth, "pose3", outages=[[20.0, 50.0]]).metrics["outages"]
    assert s["end_error_m"] == pytest.approx(9.0)
    (late,) = outage_errors(t, delta, [[90.0, 130.0]])  # past the scored epochs: no end, the worst seen
    assert late["end_error_m"] is None and late["max_error_m"] == pytest.approx(0.0)
    assert outage_errors(t, delta, [[200.0, 230.0]])[0]["max_error_m"] is None


def test_forward_axis_from_rest_finds_the_mounting():
    p = get("gnss-ins")
    for seed in range(3):
        rec = simulated_recording(seed, duration=30.0)
        imu = rec["imu"]
        n = int((STATIC_S - 0.5) * RATE)
        d, speed = forward_from_rest(imu["gyro"], imu["accel"], RATE, n, FRAME)
        # the vehicle leaves its rest at the figure-eight's initial speed, along its forward axis: the
        # velocity from rest in IMU axes points along MOUNT's first column (the bias tilt: ~1.7 deg)
        v0 = np.linalg.norm(PATH.position(np.zeros(1))[1])
        assert np.degrees(np.arccos(d @ MOUNT[:, 0])) < 3.0 and speed == pytest.approx(v0, rel=0.05)
    result = p.run(rec, p.resolve({**SETTINGS, "forward_axis": None}), None, lambda it, **k: it)
    np.testing.assert_allclose(
        np.asarray(result.extra_metrics["mounting_R_body_vehicle"])[:, 0], MOUNT[:, 0], atol=0.05
    )
