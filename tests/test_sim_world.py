"""The simulator's motion: reproducibility, the odometry against ground truth (with and without systematic
errors), waypoint following, metadata, user errors and the demo scenario."""

from __future__ import annotations

import json

import numpy as np
import pytest

from locmap.data.recording import LandmarkMap
from locmap.data.sim import (
    BeaconSensorConfig,
    GnssConfig,
    LandmarkSensorConfig,
    RobotConfig,
    World,
    default_world,
    demo_scenario,
    simulate,
)
from locmap.errors import InputError
from locmap.geometry.angles import wrap

SENSORS = (
    LandmarkSensorConfig(p_detect=0.9, clutter_rate=0.5, p_outlier=0.05),
    BeaconSensorConfig(),
    GnssConfig(),
)


def run(seed=0, robot=None, sensors=SENSORS, duration=20.0):
    rng = np.random.default_rng(seed)
    world = default_world(rng)
    return simulate(world, robot or RobotConfig(), sensors, duration, rng)


def dead_reckon(drive, start, wheels):
    poses = [np.asarray(start, dtype=float)]
    for u in wheels:
        poses.append(drive.f(poses[-1], u))
    return np.array(poses)


def streams_equal(a, b):
    if set(a.streams) != set(b.streams):
        return False
    for name in a.streams:
        sa, sb = a[name], b[name]
        if not np.array_equal(sa.t, sb.t):
            return False
        for k in {**sa.fields, **sa.ragged}:
            if not np.array_equal(sa[k], sb[k]):
                return False
    return np.array_equal(a.groundtruth.xyz, b.groundtruth.xyz)


def test_same_seed_same_recording_other_seed_other():
    a, b, c = run(5), run(5), run(6)
    assert streams_equal(a, b)
    assert not np.allclose(a.groundtruth.xyz, c.groundtruth.xyz)
    assert not np.array_equal(a["landmarks"]["range"][:10], c["landmarks"]["range"][:10])
    # the metadata's generator state reproduces the run
    world = default_world(np.random.default_rng(5))
    rng = np.random.default_rng()
    rng.bit_generator.state = a.metadata["rng_state"]
    assert streams_equal(simulate(world, RobotConfig(), SENSORS, 20.0, rng), a)


def test_adding_a_sensor_leaves_the_motion_unchanged():
    a = run(2, sensors=SENSORS[:1])
    b = run(2, sensors=SENSORS)
    np.testing.assert_array_equal(a.groundtruth.xyz, b.groundtruth.xyz)
    np.testing.assert_array_equal(a["wheels"]["left"], b["wheels"]["left"])
    np.testing.assert_array_equal(a["landmarks"]["range"], b["landmarks"]["range"])


def test_odometry_reproduces_truth_without_random_errors():
    rec = run(1, RobotConfig(k_left=0.0), sensors=())
    robot = RobotConfig()
    wheels = np.column_stack([rec["wheels"]["left"], rec["wheels"]["right"]])
    truth = rec.groundtruth.planar
    np.testing.assert_allclose(dead_reckon(robot.drive, truth[0], wheels), truth, atol=1e-9)
    # the commanded velocities are the wheels' body velocities: v dt, omega dt = forward(wheels)
    dt = 1.0 / robot.odometry_rate
    np.testing.assert_allclose(rec["velocity"]["v"] * dt, robot.drive.forward(wheels)[:, 0], atol=1e-12)
    np.testing.assert_allclose(rec["velocity"]["omega"] * dt, robot.drive.forward(wheels)[:, 1], atol=1e-12)
    assert rec["velocity"].t[0] == 0.0 and rec["wheels"].t[0] == pytest.approx(0.1)
    # at most speed * duration (it slows down to turn), most of it
    assert 6.0 < np.sum(np.linalg.norm(np.diff(truth[:, :2], axis=0), axis=1)) <= 10.0


def test_systematic_errors_move_the_truth_not_the_encoders():
    robot = RobotConfig(k_left=0.0, E_d=1.03, E_b=0.95)
    rec = run(1, robot, sensors=())
    wheels = np.column_stack([rec["wheels"]["left"], rec["wheels"]["right"]])
    truth = rec.groundtruth.planar
    np.testing.assert_allclose(dead_reckon(robot.actual_drive, truth[0], wheels), truth, atol=1e-9)
    nominal = dead_reckon(robot.drive, truth[0], wheels)
    assert np.max(np.abs(wrap(nominal[:, 2] - truth[:, 2]))) > 0.1
    assert rec.metadata["E_d"] == 1.03 and rec.metadata["E_b"] == 0.95


def test_waypoints_are_visited_in_order_and_the_robot_stops_at_the_last():
    wp = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [-2.0, 3.0]])
    robot = RobotConfig(waypoints=wp, loop=False, k_left=1e-5, reach=0.2)
    rec = run(3, robot, sensors=(), duration=60.0)
    xy = rec.groundtruth.planar[:, :2]
    first = [int(np.argmax(np.linalg.norm(xy - p, axis=1) < 0.2)) for p in wp[1:]]
    assert all(np.min(np.linalg.norm(xy - p, axis=1)) < 0.2 for p in wp)
    assert first == sorted(first)
    assert np.linalg.norm(xy[-1] - wp[-1]) < 0.2
    assert rec["velocity"]["v"][-1] == 0.0 and rec["velocity"]["omega"][-1] == 0.0
    np.testing.assert_allclose(rec.groundtruth.planar[0], [0.0, 0.0, 0.0])


def test_random_path_stays_in_the_world_and_turns_are_limited():
    robot = RobotConfig(max_turn_rate=0.8)
    rec = run(4, robot, sensors=(), duration=120.0)
    xy = rec.groundtruth.planar[:, :2]
    assert np.all(np.abs(xy) <= 10.0)
    assert np.ptp(xy[:, 0]) > 5 and np.ptp(xy[:, 1]) > 5
    assert np.max(np.abs(rec["velocity"]["omega"])) <= 0.8 + 1e-12
    assert np.max(rec["velocity"]["v"]) <= robot.speed + 1e-12


def test_metadata_records_every_parameter():
    robot = RobotConfig(E_d=1.01, k_left=2e-4, k_right=3e-4)
    rec = run(0, robot)
    meta = json.loads(json.dumps(rec.metadata))  # plain JSON
    assert meta["k_left"] == 2e-4 and meta["k_right"] == 3e-4 and meta["E_d"] == 1.01 and meta["E_b"] == 1.0
    assert meta["robot"]["odometry_rate"] == 10.0 and meta["wheel_base"] == robot.wheel_base
    lm = meta["sensors"]["landmarks"]
    assert lm["p_detect"] == 0.9 and lm["clutter_rate"] == 0.5 and lm["p_outlier"] == 0.05
    np.testing.assert_allclose(lm["R"], np.diag(np.square(LandmarkSensorConfig().std)))
    assert lm["effective_rate_hz"] == 5.0 and meta["sensors"]["gnss"]["effective_rate_hz"] == 1.0
    summary = rec.summary()
    assert summary["streams"]["wheels"]["rate_hz"] == pytest.approx(10.0)
    assert summary["streams"]["landmarks"]["rate_hz"] == pytest.approx(5.0)
    assert (
        summary["streams"]["beacons"]["events"] == 21
        and summary["landmarks"] == 20
        and summary["beacons"] == 4
    )


def test_default_world():
    world = default_world(np.random.default_rng(0), n_landmarks=30, n_beacons=6, min_separation=2.0)
    xy = world.landmarks.xy
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(30) * 99
    assert d.min() >= 2.0 and np.all(np.abs(xy) <= 10)
    assert list(world.beacons.ids) == [101, 102, 103, 104, 105, 106]
    np.testing.assert_allclose(world.beacons.xy[:4], [[-10, -10], [10, -10], [10, 10], [-10, 10]])
    np.testing.assert_allclose(world.beacons.xy[4:], [[0, -10], [10, 0]])
    with pytest.raises(InputError, match="cannot place"):
        default_world(np.random.default_rng(0), n_landmarks=500, min_separation=3.0)


def test_user_errors():
    world = World(LandmarkMap([1], [[0.0, 0.0]]))
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="speed"):
        RobotConfig(speed=-1.0)
    with pytest.raises(InputError, match="waypoints"):
        RobotConfig(waypoints=[[0.0, 0.0]])
    with pytest.raises(InputError, match="p_detect"):
        LandmarkSensorConfig(p_detect=1.5)
    with pytest.raises(InputError, match="std"):
        LandmarkSensorConfig(std=(0.1,))
    with pytest.raises(InputError, match="max_range"):
        LandmarkSensorConfig(max_range=np.inf, clutter_rate=1.0)
    with pytest.raises(InputError, match="outages"):
        GnssConfig(outages=((5.0, 1.0),))
    with pytest.raises(InputError, match="extent"):
        World(LandmarkMap([1], [[0.0, 0.0]]), extent=(1, 0, 0, 1))
    with pytest.raises(InputError, match="unique"):
        simulate(world, RobotConfig(), [LandmarkSensorConfig(), LandmarkSensorConfig()], 1.0, rng)
    with pytest.raises(InputError, match="beacons"):
        simulate(world, RobotConfig(), [BeaconSensorConfig()], 1.0, rng)
    with pytest.raises(InputError, match="rng"):
        simulate(world, RobotConfig(), [], 1.0, 42)
    with pytest.raises(InputError, match="duration"):
        simulate(world, RobotConfig(), [], 0.0, rng)


def test_demo_scenario():
    rec = demo_scenario(seed=1, duration=60.0)
    assert set(rec.streams) == {"velocity", "wheels", "landmarks"}
    assert len(rec.landmarks) == 20 and rec.metadata["seed"] == 1
    assert rec.duration == pytest.approx(60.0)
    obs = rec["landmarks"]
    assert len(obs) == 301 and np.diff(obs.offsets).mean() > 2  # several landmarks in view per scan
    xy = rec.groundtruth.planar[:, :2]
    assert np.all(np.abs(xy) < 7.5)  # on the loop around the middle of the world
    assert streams_equal(rec, demo_scenario(seed=1, duration=60.0))
