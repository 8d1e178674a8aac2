"""The simulator: a differential-drive robot among landmarks and beacons, its odometry and its sensors.

``simulate(world, robot, sensors, duration, rng)`` returns a Recording with ground truth. The robot follows
waypoints (or a seeded random path) with a proportional heading controller that sees the true pose. Each step
of 1 / ``odometry_rate`` seconds it commands velocities (v, omega), turns its wheels by the nominal inverse
kinematics of those, and moves by the *actual* drive (systematic errors E_d, E_b) with random wheel slip of
variance k |d| per wheel; the encoders report the commanded wheel travel. So dead reckoning with the nominal
``DifferentialDrive`` and ``input_noise(u, k_left, k_right)`` is exactly consistent when E_d = E_b = 1.

Streams (the field conventions of ``locmap.data.recording``):

- ``velocity``: v [m/s], omega [rad/s] commanded at t_k, holding over [t_k, t_k+1);
- ``wheels``: left, right [m] wheel travel over [t_k-1, t_k), stamped t_k;
- ``landmarks`` (``LandmarkSensorConfig``): ragged id, range, bearing, and the ground-truth fields ``true_id``
  (the landmark observed, -1 for a false detection) and ``outlier`` (True where the reading was replaced);
- ``beacons`` (``BeaconSensorConfig``): ragged id, range, true_id, outlier;
- ``gnss`` (``GnssConfig``): xyz (N, 3) of the antenna with z = 0 + noise, cov (N, 3, 3).

Sensor events fall on the odometry clock: a sensor fires every round(odometry_rate / rate) steps from t = 0,
and the metadata gives its effective rate. Randomness is split into independent generators seeded from ``rng``
for the path, the odometry and each sensor, so adding a sensor leaves the trajectory unchanged; the same
generator state gives the same Recording. The metadata records every parameter and the generator's starting
state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..errors import InputError
from ..geometry.angles import wrap
from ..models.drives import DifferentialDrive
from ..models.sensors import Position, RangeBearing
from .recording import LandmarkMap, Recording, Stream
from .trajectory import Trajectory

__all__ = [
    "BeaconSensorConfig",
    "GnssConfig",
    "LandmarkSensorConfig",
    "RobotConfig",
    "SensorConfig",
    "World",
    "default_world",
    "demo_scenario",
    "simulate",
]


@dataclass(frozen=True)
class World:
    """Point landmarks and range beacons (ids, positions [m]) inside ``extent`` = (xmin, xmax, ymin, ymax)."""

    landmarks: LandmarkMap
    beacons: LandmarkMap | None = None
    extent: tuple[float, float, float, float] = (-10.0, 10.0, -10.0, 10.0)

    def __post_init__(self):
        xmin, xmax, ymin, ymax = _floats(self.extent, "extent", 4)
        if not (xmin < xmax and ymin < ymax):
            raise InputError(f"extent must be (xmin, xmax, ymin, ymax) with min < max, got {self.extent!r}")
        object.__setattr__(self, "extent", (xmin, xmax, ymin, ymax))


@dataclass(frozen=True)
class RobotConfig:
    """A differential-drive robot and how it moves.

    ``wheel_base`` [m] and ``wheel_radius`` [m] are nominal; ``E_d`` = D_R / D_L and ``E_b`` = b_actual / b
    are its systematic errors; ``k_left``, ``k_right`` [m^2/m] the variance of each wheel's slip per metre of
    travel (``k_right`` None: same as left). It drives at ``speed`` [m/s], turning at most ``max_turn_rate``
    [rad/s] with ``heading_gain`` [1/s], toward ``waypoints`` (K, 2) in turn (cycling when ``loop``; stopping
    at the last otherwise), switching within ``reach`` [m]; without waypoints it draws random ones ``margin``
    [m] inside the world. ``initial_pose`` [x, y, theta] defaults to the first waypoint facing the second
    (random path: a random pose).
    """

    wheel_base: float = 0.235
    wheel_radius: float = 0.035
    E_d: float = 1.0
    E_b: float = 1.0
    k_left: float = 1e-4
    k_right: float | None = None
    odometry_rate: float = 10.0
    speed: float = 0.5
    max_turn_rate: float = 1.0
    heading_gain: float = 2.0
    waypoints: np.ndarray | None = None
    loop: bool = True
    reach: float = 0.3
    margin: float = 1.0
    initial_pose: np.ndarray | None = None

    def __post_init__(self):
        positive = ("wheel_base", "wheel_radius", "E_d", "E_b", "odometry_rate", "speed", "max_turn_rate")
        for name in positive + ("heading_gain", "reach"):
            _positive(getattr(self, name), name)
        for name in ("k_left", "margin") + (("k_right",) if self.k_right is not None else ()):
            _non_negative(getattr(self, name), name)
        if self.waypoints is not None:
            wp = np.asarray(self.waypoints, dtype=float)
            if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) < 2 or not np.all(np.isfinite(wp)):
                raise InputError(f"waypoints must be (K, 2) with K >= 2, got shape {wp.shape}")
            object.__setattr__(self, "waypoints", wp)
        if self.initial_pose is not None:
            object.__setattr__(self, "initial_pose", _floats(self.initial_pose, "initial_pose", 3))

    @property
    def drive(self) -> DifferentialDrive:
        """The nominal drive: what the robot, and an estimator, believe."""
        return DifferentialDrive(self.wheel_base, self.wheel_radius)

    @property
    def actual_drive(self) -> DifferentialDrive:
        """The drive that moves the robot, with the systematic errors E_d and E_b."""
        return DifferentialDrive(self.wheel_base, self.wheel_radius, E_d=self.E_d, E_b=self.E_b)


@dataclass(frozen=True)
class LandmarkSensorConfig:
    """A range-bearing sensor observing the world's landmarks, at ``offset`` [x, y, theta] on the robot.

    It fires at ``rate`` [Hz] and sees landmarks with ``min_range <= r <= max_range`` [m] and |bearing| <=
    ``fov`` / 2 [rad]; each is detected with probability ``p_detect``, read with Gaussian noise of standard
    deviations ``std`` = (range [m], bearing [rad]) (R = diag(std^2)), and with probability ``p_outlier``
    replaced by a reading drawn uniformly over the field of view. A Poisson number of false detections, mean
    ``clutter_rate`` per scan, is drawn uniformly over the field of view (id -1). ``report_ids`` False hides
    every identity (id -1): unknown data association.
    """

    rate: float = 5.0
    std: tuple[float, float] = (0.1, math.radians(2.0))
    max_range: float = 8.0
    min_range: float = 0.1
    fov: float = 2.0 * math.pi
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    p_detect: float = 1.0
    p_outlier: float = 0.0
    clutter_rate: float = 0.0
    report_ids: bool = True
    stream: str = "landmarks"

    def __post_init__(self):
        _sensor_checks(self, 2)
        if not 0.0 < self.fov <= 2.0 * math.pi:
            raise InputError(f"fov must be in (0, 2 pi] rad, got {self.fov!r}")
        _non_negative(self.clutter_rate, "clutter_rate")
        if (self.p_outlier > 0 or self.clutter_rate > 0) and not math.isfinite(self.max_range):
            raise InputError("outliers and clutter need a finite max_range to draw readings from")

    @property
    def R(self) -> np.ndarray:
        """Measurement noise covariance diag(std^2), (2, 2)."""
        return np.diag(np.square(self.std))


@dataclass(frozen=True)
class BeaconSensorConfig:
    """Ranges to the world's beacons from an antenna at ``offset``: rate [Hz], std [m], visibility, errors.

    As ``LandmarkSensorConfig`` without bearing, field of view or clutter: beacons within ``min_range`` ..
    ``max_range`` [m] are detected with probability ``p_detect``; a reading is an outlier (uniform over the
    range interval) with probability ``p_outlier``.
    """

    rate: float = 1.0
    std: float = 0.1
    max_range: float = 30.0
    min_range: float = 0.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    p_detect: float = 1.0
    p_outlier: float = 0.0
    stream: str = "beacons"

    def __post_init__(self):
        _sensor_checks(self, 1)
        if self.p_outlier > 0 and not math.isfinite(self.max_range):
            raise InputError("outliers need a finite max_range to draw readings from")

    @property
    def R(self) -> np.ndarray:
        """Measurement noise covariance [[std^2]], (1, 1)."""
        return np.array([[self.std**2]])


@dataclass(frozen=True)
class GnssConfig:
    """Position fixes of an antenna at ``offset`` at ``rate`` [Hz], noise ``std`` = (x, y, z) [m].

    A fix is lost with probability ``p_drop``, and always inside the ``outages`` windows ((t0, t1) [s], t0 <=
    t < t1).
    """

    rate: float = 1.0
    std: tuple[float, float, float] = (1.0, 1.0, 2.0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    p_drop: float = 0.0
    outages: tuple[tuple[float, float], ...] = ()
    stream: str = "gnss"

    def __post_init__(self):
        _positive(self.rate, "rate")
        std = _floats(self.std, "std", 3)
        if np.any(std < 0):
            raise InputError(f"std must be non-negative, got {self.std!r}")
        object.__setattr__(self, "std", tuple(std))
        object.__setattr__(self, "offset", tuple(_floats(self.offset, "offset", 3)))
        _probability(self.p_drop, "p_drop")
        windows = (
            np.asarray(self.outages, dtype=float).reshape(-1, 2) if len(self.outages) else np.zeros((0, 2))
        )
        if not np.all(np.isfinite(windows)) or np.any(windows[:, 1] < windows[:, 0]):
            raise InputError(f"outages must be (t0, t1) pairs with t0 <= t1, got {self.outages!r}")
        object.__setattr__(self, "outages", tuple(map(tuple, windows.tolist())))

    @property
    def R(self) -> np.ndarray:
        """Measurement noise covariance diag(std^2), (3, 3)."""
        return np.diag(np.square(self.std))


SensorConfig = LandmarkSensorConfig | BeaconSensorConfig | GnssConfig


def simulate(
    world: World,
    robot: RobotConfig,
    sensors: Sequence[SensorConfig],
    duration: float,
    rng: np.random.Generator,
    name: str = "sim",
) -> Recording:
    """Simulate ``duration`` [s] of ``robot`` in ``world`` with ``sensors``; a Recording with ground truth."""
    _positive(duration, "duration")
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng must be a numpy.random.Generator")
    names = [s.stream for s in sensors]
    if len(set(names)) != len(names) or {"velocity", "wheels"} & set(names):
        raise InputError(f"sensor stream names must be unique and not velocity/wheels, got {names}")
    start_state = rng.bit_generator.state
    seeds = rng.integers(0, 2**63, size=2 + len(sensors))  # the first seeds do not depend on len(sensors)
    path_rng, odo_rng, *sensor_rngs = (np.random.default_rng(int(s)) for s in seeds)

    t, truth, commands, wheels = _drive(world, robot, duration, path_rng, odo_rng)
    streams = {
        "velocity": Stream(t[:-1], {"v": commands[:, 0], "omega": commands[:, 1]}),
        "wheels": Stream(t[1:], {"left": wheels[:, 0], "right": wheels[:, 1]}),
    }
    sensor_meta = {}
    for cfg, srng in zip(sensors, sensor_rngs, strict=True):
        steps = max(1, round(robot.odometry_rate / cfg.rate))
        idx = np.arange(0, len(t), steps)
        if isinstance(cfg, GnssConfig):
            streams[cfg.stream] = _gnss(cfg, t[idx], truth[idx], srng)
        else:
            streams[cfg.stream] = _detections(cfg, world, t[idx], truth[idx], srng)
        sensor_meta[cfg.stream] = {
            "type": type(cfg).__name__,
            **_plain(asdict(cfg)),
            "effective_rate_hz": robot.odometry_rate / steps,
            "R": cfg.R.tolist(),
        }

    metadata = {
        "source": "locmap.data.sim",
        "frame": "world",
        "duration_s": float(duration),
        "drive": "differential",
        "wheel_base": robot.wheel_base,
        "wheel_radius": robot.wheel_radius,
        "E_d": robot.E_d,
        "E_b": robot.E_b,
        "k_left": robot.k_left,
        "k_right": robot.k_left if robot.k_right is None else robot.k_right,
        "odometry_rate_hz": robot.odometry_rate,
        "robot": _plain(asdict(robot)),
        "world": {"extent": list(world.extent), "landmarks": len(world.landmarks), "beacons": _count(world)},
        "sensors": sensor_meta,
        "rng_state": start_state,
    }
    gt = Trajectory.from_planar(t, truth)
    return Recording(name, streams, world.landmarks, world.beacons, gt, metadata)


def default_world(
    rng: np.random.Generator,
    n_landmarks: int = 20,
    n_beacons: int = 4,
    extent: tuple[float, float, float, float] = (-10.0, 10.0, -10.0, 10.0),
    min_separation: float = 1.5,
) -> World:
    """Landmarks (ids 1..M) drawn uniformly in ``extent``, keeping those at least ``min_separation`` [m] from
    the ones already kept, and ``n_beacons`` beacons (ids 101..) along the boundary, corners first."""
    xmin, xmax, ymin, ymax = _floats(extent, "extent", 4)
    candidates = rng.uniform((xmin, ymin), (xmax, ymax), size=(100 * n_landmarks, 2))
    points = np.empty((n_landmarks, 2))
    placed = 0
    for p in candidates:
        if placed == n_landmarks:
            break
        if np.all(np.hypot(*(points[:placed] - p).T) >= min_separation):
            points[placed] = p
            placed += 1
    if placed < n_landmarks:
        raise InputError(f"cannot place {n_landmarks} landmarks {min_separation} m apart in extent {extent}")
    perimeter = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
    corners = [
        perimeter[i % 4] + (i // 4) * 0.5 * (perimeter[(i + 1) % 4] - perimeter[i % 4]) for i in range(8)
    ]
    if n_beacons > len(corners):
        raise InputError(f"n_beacons must be at most {len(corners)}, got {n_beacons}")
    landmarks = LandmarkMap(np.arange(1, n_landmarks + 1), points)
    beacons = LandmarkMap(np.arange(101, 101 + n_beacons), np.array(corners[:n_beacons]).reshape(-1, 2))
    return World(landmarks, beacons if n_beacons else None, (xmin, xmax, ymin, ymax))


def demo_scenario(
    seed: int = 0, duration: float = 180.0, sensors: Sequence[SensorConfig] | None = None, **robot
) -> Recording:
    """The robot demo: a loop around a 20 m square world with 20 landmarks and 4 beacons, odometry at 10 Hz
    and a range-bearing sensor at 5 Hz (8 m, 180 degrees field of view). ``robot`` overrides RobotConfig
    fields."""
    rng = np.random.default_rng(seed)
    world = default_world(rng)
    loop = np.array([[-6.0, -6.0], [6.0, -6.0], [6.0, 6.0], [-6.0, 6.0]])
    config = RobotConfig(**{"waypoints": loop, **robot})
    if sensors is None:
        sensors = (LandmarkSensorConfig(rate=5.0, max_range=8.0, fov=math.pi),)
    rec = simulate(world, config, sensors, duration, rng, name=f"demo-seed{seed}")
    return replace(rec, metadata={**rec.metadata, "seed": seed})


# --- the robot's motion -------------------------------------------------------------------------------------


def _drive(world: World, robot: RobotConfig, duration: float, path_rng, odo_rng):
    """Times (N+1,), true poses (N+1, 3), commands (N, 2) [v, omega] and encoder wheel travels (N, 2)."""
    dt = 1.0 / robot.odometry_rate
    n = max(1, round(duration * robot.odometry_rate))
    t = np.arange(n + 1) * dt
    nominal, actual = robot.drive, robot.actual_drive
    k = np.array([robot.k_left, robot.k_left if robot.k_right is None else robot.k_right])
    slip_unit = odo_rng.standard_normal((n, 2))
    pose, target, targets = _start(world, robot, path_rng)
    truth = np.empty((n + 1, 3))
    truth[0] = pose
    commands = np.empty((n, 2))
    wheels = np.empty((n, 2))
    for i in range(n):
        target = _next_target(pose, target, targets, robot, world, path_rng)
        v, omega = _steer(pose, target, robot)
        commands[i] = v, omega
        turned = nominal.inverse([v * dt, omega * dt])
        wheels[i] = turned
        pose = actual.f(pose, turned + slip_unit[i] * np.sqrt(k * np.abs(turned)))
        truth[i + 1] = pose
    return t, truth, commands, wheels


def _start(world: World, robot: RobotConfig, path_rng):
    """Initial pose, the first target (None: stopped) and the waypoint cursor [waypoints or None, index]."""
    if robot.waypoints is not None:
        wp = robot.waypoints
        if robot.initial_pose is not None:
            return robot.initial_pose.copy(), wp[0], [wp, 0]
        heading = math.atan2(wp[1, 1] - wp[0, 1], wp[1, 0] - wp[0, 0])
        return np.array([wp[0, 0], wp[0, 1], heading]), wp[1], [wp, 1]
    if robot.initial_pose is not None:
        pose = robot.initial_pose.copy()
    else:
        pose = np.append(_random_point(world, robot, path_rng), path_rng.uniform(-math.pi, math.pi))
    return pose, _random_point(world, robot, path_rng), [None, 0]


def _next_target(pose, target, cursor, robot: RobotConfig, world: World, path_rng):
    """The target after ``target`` once the robot is within ``reach`` of it (None when the path has ended)."""
    while target is not None and math.hypot(target[0] - pose[0], target[1] - pose[1]) < robot.reach:
        wp, i = cursor
        if wp is None:
            target = _random_point(world, robot, path_rng)
        elif i + 1 < len(wp) or robot.loop:
            cursor[1] = (i + 1) % len(wp)
            target = wp[cursor[1]]
        else:
            target = None
    return target


def _steer(pose, target, robot: RobotConfig) -> tuple[float, float]:
    """Proportional heading control: omega = clip(gain * heading error), v = speed * max(cos(error), 0)."""
    if target is None:
        return 0.0, 0.0
    error = float(wrap(math.atan2(target[1] - pose[1], target[0] - pose[0]) - pose[2]))
    omega = max(-robot.max_turn_rate, min(robot.max_turn_rate, robot.heading_gain * error))
    return robot.speed * max(math.cos(error), 0.0), omega


def _random_point(world: World, robot: RobotConfig, path_rng) -> np.ndarray:
    xmin, xmax, ymin, ymax = world.extent
    m = min(robot.margin, 0.49 * (xmax - xmin), 0.49 * (ymax - ymin))
    return path_rng.uniform((xmin + m, ymin + m), (xmax - m, ymax - m))


# --- the sensors --------------------------------------------------------------------------------------------


def _detections(cfg, world: World, t, poses, rng) -> Stream:
    """Range(-bearing) detections of the landmarks or beacons from true ``poses`` (E, 3) at times ``t``."""
    with_bearing = isinstance(cfg, LandmarkSensorConfig)
    lmap = world.landmarks if with_bearing else world.beacons
    if lmap is None or len(lmap) == 0:
        raise InputError(
            f"sensor {cfg.stream!r} needs {'landmarks' if with_bearing else 'beacons'} in the world"
        )
    E, M = len(t), len(lmap)
    fov = cfg.fov if with_bearing else 2.0 * math.pi
    std = np.atleast_1d(np.asarray(cfg.std, dtype=float))
    exact = RangeBearing(offset=np.asarray(cfg.offset)).predict(poses, lmap.xy[:, :2])  # (E, M, 2)
    visible = (exact[..., 0] >= cfg.min_range) & (exact[..., 0] <= cfg.max_range)
    visible &= np.abs(exact[..., 1]) <= 0.5 * fov
    detected = visible & (rng.random((E, M)) < cfg.p_detect)
    z = exact[..., : len(std)] + std * rng.standard_normal((E, M, len(std)))
    outlier = rng.random((E, M)) < cfg.p_outlier
    z = np.where(outlier[..., None], _uniform_readings(cfg, fov, (E, M), rng)[..., : len(std)], z)
    event, mark = np.nonzero(detected)
    clutter_rate = getattr(cfg, "clutter_rate", 0.0)
    n_clutter = rng.poisson(clutter_rate, E) if clutter_rate > 0 else np.zeros(E, dtype=np.int64)
    clutter = _uniform_readings(cfg, fov, (int(n_clutter.sum()),), rng)[:, : len(std)]
    reported = lmap.ids[mark] if getattr(cfg, "report_ids", True) else np.full(len(mark), -1)

    event = np.concatenate([event, np.repeat(np.arange(E), n_clutter)])
    values = np.concatenate([z[detected], clutter])
    ids = np.concatenate([reported, np.full(len(clutter), -1)]).astype(np.int64)
    true_ids = np.concatenate([lmap.ids[mark], np.full(len(clutter), -1)]).astype(np.int64)
    flags = np.concatenate([outlier[detected], np.zeros(len(clutter), dtype=bool)])
    if with_bearing:
        values[:, 1] = wrap(values[:, 1])
        order = np.lexsort((values[:, 1], event))  # a scan reports its detections by bearing
    else:
        order = np.lexsort((ids, event))
    ragged = {
        "id": ids[order],
        "range": values[order, 0],
        "true_id": true_ids[order],
        "outlier": flags[order],
    }
    if with_bearing:
        ragged["bearing"] = values[order, 1]
    offsets = np.concatenate([[0], np.cumsum(np.bincount(event, minlength=E))])
    return Stream(t, {}, ragged, offsets)


def _uniform_readings(cfg, fov: float, shape: tuple[int, ...], rng) -> np.ndarray:
    """Readings [range, bearing] drawn uniformly over the sensor's range interval and field of view."""
    r = rng.uniform(cfg.min_range, cfg.max_range, shape) if math.isfinite(cfg.max_range) else np.zeros(shape)
    b = rng.uniform(-0.5 * fov, 0.5 * fov, shape)
    return np.stack([r, b], axis=-1)


def _gnss(cfg: GnssConfig, t, poses, rng) -> Stream:
    """Antenna positions with noise diag(std^2); dropped fixes and outage windows removed."""
    xy = Position(offset=np.asarray(cfg.offset)).h(poses)
    xyz = np.column_stack([xy, np.zeros(len(t))]) + np.asarray(cfg.std) * rng.standard_normal((len(t), 3))
    keep = rng.random(len(t)) >= cfg.p_drop
    for t0, t1 in cfg.outages:
        keep &= ~((t >= t0) & (t < t1))
    cov = np.broadcast_to(cfg.R, (int(keep.sum()), 3, 3)).copy()
    return Stream(t[keep], {"xyz": xyz[keep], "cov": cov})


# --- checks and plain metadata ------------------------------------------------------------------------------


def _sensor_checks(cfg, k: int) -> None:
    _positive(cfg.rate, "rate")
    std = _floats(cfg.std, "std", k) if k > 1 else _floats([cfg.std], "std", 1)
    if np.any(std < 0):
        raise InputError(f"std must be non-negative, got {cfg.std!r}")
    object.__setattr__(cfg, "offset", tuple(_floats(cfg.offset, "offset", 3)))
    _non_negative(cfg.min_range, "min_range")
    if not cfg.max_range > cfg.min_range:
        raise InputError(f"max_range must exceed min_range, got {cfg.max_range!r} <= {cfg.min_range!r}")
    _probability(cfg.p_detect, "p_detect")
    _probability(cfg.p_outlier, "p_outlier")


def _floats(value, name: str, n: int) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {n} numbers, got {value!r}") from None
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be {n} finite numbers, got {value!r}")
    return a


def _positive(value, name: str) -> None:
    if not (isinstance(value, int | float | np.number) and math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a finite positive number, got {value!r}")


def _non_negative(value, name: str) -> None:
    if not (isinstance(value, int | float | np.number) and math.isfinite(value) and value >= 0):
        raise InputError(f"{name} must be a finite non-negative number, got {value!r}")


def _probability(value, name: str) -> None:
    if not (isinstance(value, int | float | np.number) and 0.0 <= value <= 1.0):
        raise InputError(f"{name} must be a probability in [0, 1], got {value!r}")


def _plain(d: dict) -> dict:
    """The dict with arrays as lists, for JSON."""
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


def _count(world: World) -> int:
    return 0 if world.beacons is None else len(world.beacons)
