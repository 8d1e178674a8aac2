"""cooperative-localization: one centralized EKF over all robots, with their readings of one another.

The state stacks one block per robot, ``[x, y, theta]`` or, with ``calibrate``, the calibrated command state
``[x, y, theta, k_v, k_w, b_w]`` of ``locmap.localization.calibration`` (15 or 30 states for MR.CLAM's five
robots). Each robot's block moves by its own held velocity commands (delayed by ``lag``), through the
single-robot filter's models: ``CommandCalibration.step`` (or the ``Unicycle``) with the input noise of
``Unicycle.input_noise``. A robot's landmark reading (range, bearing of a mapped landmark, ``landmarks``
stream) updates its block; its reading of another robot (``robots`` stream: id = the observed robot's number,
range, bearing) updates both blocks through h(x_i, p_j) = range and bearing of robot j's position p_j from
robot i's pose x_i, whose Jacobian [H_r on block i, H_l on p_j] carries the correction to both and
correlates them. Every update passes the NIS chi-square gate.

The robots share one clock. Propagation is lazy: a robot's block is advanced to a time only when one of its
readings, a reading of it, or an estimate epoch needs it there (a block's prediction involves no other block,
so this equals advancing all of them together). A robot enters the filter at its own first closed-form fix
from landmarks (``localization.ekf.first_fix``, as ``ekf-localization`` starts), uncorrelated with the others;
readings of a robot not yet started are skipped and counted. Estimates: every robot at each ``epoch`` of the
shared clock, and a robot after each of its updates.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..data.recording import Recording, Stream
from ..errors import SettingsError
from ..estimation import ekf
from ..estimation.gaussian import Gaussian
from ..geometry.angles import wrap
from ..localization.calibration import STATE_LABELS, CommandCalibration
from ..localization.ekf import first_fix
from ..models.motion import Unicycle, velocity_increment
from ..models.sensors import RangeBearing
from ..odometry.dead_reckoning import dead_reckon
from .base import Pipeline, Result, Setting

SETTINGS = (
    Setting("init", "data", "", "data: each robot's first fix from landmarks; truth: the true poses"),
    Setting("init_window", 5.0, "s", "readings of a first fix lie within this window"),
    Setting("init_landmarks", 3, "", "distinct landmarks a first fix needs (at least 2)"),
    Setting("range_std", 0.15, "m", "landmark range noise (standard deviation)"),
    Setting("bearing_std", 0.02, "rad", "landmark bearing noise (standard deviation)"),
    Setting("robot_range_std", 0.15, "m", "range noise of a reading of another robot"),
    Setting("robot_bearing_std", 0.02, "rad", "bearing noise of a reading of another robot"),
    Setting("use_robots", True, "", "use the robots' readings of each other (false: independent filters)"),
    Setting("gate", 0.99, "", "chi-square probability of the NIS validation gate (1 disables it)"),
    Setting("alpha", [0.01, 0.001, 0.001, 0.0001], "", "input noise (a1 rad, a2 rad^2/m, a3 m, a4 m^2/rad)"),
    Setting("calibrate", True, "", "estimate each robot's speed/turn-rate scales and turn-rate error online"),
    Setting("lag", 0.2, "s", "dead time between a logged command and the drive acting on it"),
    Setting("scale_prior_std", [0.1, 0.3], "", "prior standard deviation of the speed and turn-rate scales"),
    Setting(
        "scale_walk", [0.002, 0.01], "1/sqrt(s)", "random-walk density of the speed and turn-rate scales"
    ),
    Setting("bias_std", 0.05, "rad/s", "stationary std of the correlated turn-rate error"),
    Setting("bias_tau", 2.0, "s", "correlation time of the turn-rate error"),
    Setting("epoch", 0.1, "s", "longest time between estimate epochs"),
)

_COMMAND, _LANDMARK, _ROBOT = 0, 1, 2
_SENSOR = RangeBearing()
_UNICYCLE = Unicycle()


def run(recordings: list[Recording], settings: dict, rng: np.random.Generator, progress) -> list[Result]:
    """One Result per Recording (robot), in order, from the joint filter over all of them."""
    s = _checked(settings)
    recs = [_delayed(rec, s["lag"]) for rec in _checked_recordings(recordings)]
    number = {int(rec.metadata["robot"]): i for i, rec in enumerate(recs)}
    readings = [_readings(rec["landmarks"]) for rec in recs]
    rows = [rec.landmarks.index(obs[1]) for rec, obs in zip(recs, readings, strict=True)]
    R = np.diag([s["range_std"] ** 2, s["bearing_std"] ** 2])
    R_robot = np.diag([s["robot_range_std"] ** 2, s["robot_bearing_std"] ** 2])
    starts = [_start(rec, s, *obs, R) for rec, obs in zip(recs, readings, strict=True)]
    calibration = CommandCalibration(tuple(s["scale_walk"]), s["bias_std"], s["bias_tau"])
    filt = JointFilter(len(recs), 6 if s["calibrate"] else 3, calibration if s["calibrate"] else None)
    t, kind, robot, index = _events(recs, s["use_robots"])
    commands = [np.column_stack([rec["velocity"]["v"], rec["velocity"]["omega"]]) for rec in recs]
    sightings = [_readings(rec["robots"]) for rec in recs]
    gate = None if s["gate"] >= 1 else s["gate"]
    counters = [dict.fromkeys(_COUNTERS, 0) for _ in recs]
    order = np.argsort([start[0] for start in starts], kind="stable")
    pending = list(order)  # robots not started yet, by start time
    due = min(start[0] for start in starts)
    for k in progress(range(len(t)), total=len(t), desc="cooperative"):
        tk = float(t[k])
        while (pending and starts[pending[0]][0] <= tk) or due < tk:
            first = starts[pending[0]][0] if pending else np.inf
            if first <= tk and (first <= due or due >= tk):
                i = pending.pop(0)
                filt.start(i, first, _prior(starts[i][1], s))
            else:
                filt.epoch(due, s["alpha"])
                due += s["epoch"]
        i, j = int(robot[k]), int(index[k])
        if kind[k] == _COMMAND:
            filt.command(i, tk, commands[i][j], s["alpha"])
        elif not filt.active[i] or tk <= starts[i][0]:
            counters[i]["before_fix"] += 1
        elif kind[k] == _LANDMARK:
            row = rows[i][j]
            if row < 0:
                counters[i]["unknown_id"] += 1
            else:
                landmark = recs[i].landmarks.xy[row, :2]
                used = filt.observe_landmark(i, tk, landmark, readings[i][2][j], R, gate, s["alpha"])
                counters[i]["used" if used else "gated_out"] += 1
        else:
            _, ids, z = sightings[i]
            target = number.get(int(ids[j]), -1)
            if target < 0 or target == i:
                counters[i]["robot_unknown_id"] += 1
            elif not filt.active[target]:
                counters[i]["robot_not_started"] += 1
            else:
                used = filt.observe_robot(i, target, tk, z[j], R_robot, gate, s["alpha"])
                counters[i]["robot_used" if used else "robot_gated_out"] += 1
    filt.epoch(float(t[-1]), s["alpha"])
    return [_result(filt, i, counters[i], starts[i][0], s["calibrate"]) for i in range(len(recs))]


_COUNTERS = (
    "used",
    "gated_out",
    "unknown_id",
    "before_fix",
    "robot_used",
    "robot_gated_out",
    "robot_not_started",
    "robot_unknown_id",
)


class JointFilter:
    """The centralized belief over ``robots`` blocks of ``block`` states each (3: pose; 6: pose and command
    calibration ``calibration``), each block with its own clock, held command and record of estimates."""

    def __init__(self, robots: int, block: int, calibration: CommandCalibration | None):
        n = robots * block
        self.block, self.calibration = block, calibration
        self.belief = Gaussian._trusted(np.zeros(n), np.eye(n))
        self.active = np.zeros(robots, dtype=bool)
        self.time = np.full(robots, -np.inf)
        self.held = [None] * robots
        self.records: list[list[tuple[float, np.ndarray, np.ndarray]]] = [[] for _ in range(robots)]

    def start(self, i: int, t: float, prior: Gaussian) -> None:
        """Start robot ``i`` at time ``t`` with belief ``prior`` over its block, uncorrelated with others."""
        b = self._slice(i)
        x, P = self.belief.mean.copy(), self.belief.cov.copy()
        x[b] = prior.mean
        P[b, :] = 0.0
        P[:, b] = 0.0
        P[b, b] = prior.cov
        self.belief = Gaussian._trusted(x, P)
        self.active[i], self.time[i] = True, t
        self._record(i, t)

    def command(self, i: int, t: float, u, alpha) -> None:
        """Robot ``i``'s new held command ``u`` [v, omega] from time ``t`` on."""
        if self.active[i]:
            self.advance(i, t, alpha)
        self.held[i] = np.asarray(u, dtype=float)

    def advance(self, i: int, t: float, alpha) -> None:
        """Move robot ``i``'s block to time ``t`` under its held command (no motion before the first)."""
        dt = t - self.time[i]
        if dt > 0.0 and self.held[i] is not None:
            u = velocity_increment(self.held[i][0], self.held[i][1], dt)
            U = _UNICYCLE.input_noise(u, alpha)
            if self.calibration is None:
                model, Q = _UNICYCLE, None
            else:
                model, Q = self.calibration.step(dt), self.calibration.Q(dt)
            n = self.belief.dim
            self.belief = ekf.predict(
                self.belief, BlockMotion(model, self._slice(i), n), u, U, _spread(Q, i, n)
            )
        self.time[i] = max(self.time[i], t)

    def observe_landmark(self, i: int, t: float, landmark, z, R, gate, alpha) -> bool:
        """Update with robot ``i``'s reading ``z`` [r, b] of ``landmark`` [x, y] at ``t``; True: accepted."""
        self.advance(i, t, alpha)
        return self._update(
            SightingModel(self.block, i, None, np.asarray(landmark, float)), z, R, gate, (i,), t
        )

    def observe_robot(self, i: int, j: int, t: float, z, R, gate, alpha) -> bool:
        """Update with robot ``i``'s reading ``z`` [r, b] of robot ``j``'s position at ``t``; True: used."""
        self.advance(i, t, alpha)
        self.advance(j, t, alpha)
        return self._update(SightingModel(self.block, i, j, None), z, R, gate, (i, j), t)

    def epoch(self, t: float, alpha) -> None:
        """Advance every started robot to ``t`` and record it."""
        for i in np.flatnonzero(self.active):
            self.advance(int(i), t, alpha)
            self._record(int(i), t)

    def _update(self, model, z, R, gate, robots, t) -> bool:
        belief, info = ekf.update(self.belief, np.asarray(z, dtype=float), model, R, gate=gate)
        if info.accepted:
            self.belief = belief
            for i in robots:
                self._record(i, t)
        return info.accepted

    def _record(self, i: int, t: float) -> None:
        b = self._slice(i)
        entry = (t, self.belief.mean[b].copy(), self.belief.cov[b, b].copy())
        if self.records[i] and self.records[i][-1][0] == t:
            self.records[i][-1] = entry
        else:
            self.records[i].append(entry)

    def _slice(self, i: int) -> slice:
        return slice(i * self.block, (i + 1) * self.block)


@dataclass(frozen=True)
class BlockMotion:
    """A motion model of one block ``part`` of an ``n``-state (the others stay): f, jacobians, normalize."""

    model: object
    part: slice
    n: int

    def f(self, x, u) -> np.ndarray:
        out = np.array(x, dtype=float)
        out[self.part] = self.model.f(x[self.part], u)
        return out

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        Fb, Gb = self.model.jacobians(x[self.part], u)
        F = np.eye(self.n)
        F[self.part, self.part] = Fb
        G = np.zeros((self.n, Gb.shape[-1]))
        G[self.part] = Gb
        return F, G


@dataclass(frozen=True)
class SightingModel:
    """Range and bearing seen from robot ``i``'s pose of a fixed ``landmark`` [x, y] or of robot ``j``'s
    position, in a state of ``block``-sized robot blocks (world frame; m and rad)."""

    block: int
    i: int
    j: int | None
    landmark: np.ndarray | None

    def h(self, x) -> np.ndarray:
        return _SENSOR.h(self._pose(x), self._target(x))

    def jacobian(self, x) -> np.ndarray:
        H_r, H_l = _SENSOR.jacobians(self._pose(x), self._target(x))
        H = np.zeros((2, len(x)))
        o = self.i * self.block
        H[:, o : o + 3] = H_r
        if self.j is not None:
            o = self.j * self.block
            H[:, o : o + 2] = H_l
        return H

    def residual(self, z, zhat) -> np.ndarray:
        return _SENSOR.residual(z, zhat)

    def normalize(self, x) -> np.ndarray:
        x = np.array(x, dtype=float)
        x[2 :: self.block] = wrap(x[2 :: self.block])
        return x

    def _pose(self, x):
        return x[self.i * self.block : self.i * self.block + 3]

    def _target(self, x):
        if self.j is None:
            return self.landmark
        return x[self.j * self.block : self.j * self.block + 2]


def _spread(Q, i: int, n: int):
    """A block's process noise ``Q`` placed at robot ``i``'s block of an ``n``-state (None stays None)."""
    if Q is None:
        return None
    b = Q.shape[0]
    out = np.zeros((n, n))
    out[i * b : (i + 1) * b, i * b : (i + 1) * b] = Q
    return out


def _result(filt: JointFilter, i: int, counters: dict, t0: float, calibrate: bool) -> Result:
    rec = filt.records[i]
    t = np.array([r[0] for r in rec])
    means = np.stack([r[1] for r in rec])
    covs = np.stack([r[2] for r in rec])
    extra = {"start_time": t0}
    if calibrate:
        extra.update({f"final_{k}": float(means[-1, m]) for m, k in enumerate(STATE_LABELS) if m >= 3})
    return Result(t, means[:, :3], covs[:, :3, :3], counters=counters, extra_metrics=extra)


def _checked(settings: dict) -> dict:
    s = dict(settings)
    if s["init"] not in ("data", "truth"):
        raise SettingsError(f"init must be 'data' or 'truth', got {s['init']!r}")
    if not isinstance(s["init_landmarks"], int) or s["init_landmarks"] < 2:
        raise SettingsError(f"init_landmarks must be an integer >= 2, got {s['init_landmarks']!r}")
    positive = ("range_std", "bearing_std", "robot_range_std", "robot_bearing_std", "bias_tau", "epoch")
    for key in positive:
        if not isinstance(s[key], int | float) or not s[key] > 0:
            raise SettingsError(f"{key} must be a positive number, got {s[key]!r}")
    for key in ("init_window", "lag", "bias_std"):
        if not isinstance(s[key], int | float) or s[key] < 0:
            raise SettingsError(f"{key} must be a non-negative number, got {s[key]!r}")
    if not isinstance(s["gate"], int | float) or not 0 < s["gate"] <= 1:
        raise SettingsError(f"gate must be a probability in (0, 1], got {s['gate']!r}")
    for key, n in (("alpha", 4), ("scale_prior_std", 2), ("scale_walk", 2)):
        v = s[key]
        if not (
            isinstance(v, list) and len(v) == n and all(isinstance(a, int | float) and a >= 0 for a in v)
        ):
            raise SettingsError(f"{key} must be a list of {n} non-negative numbers, got {v!r}")
    for key in ("calibrate", "use_robots"):
        if not isinstance(s[key], bool):
            raise SettingsError(f"{key} must be true or false, got {s[key]!r}")
    return s


def _checked_recordings(recordings) -> list[Recording]:
    recs = list(recordings)
    if not recs:
        raise SettingsError("cooperative-localization needs the recordings of the robots (--robot all)")
    seen = set()
    for rec in recs:
        for name in ("velocity", "landmarks", "robots"):
            if name not in rec:
                raise SettingsError(f"recording {rec.name!r} has no {name!r} stream")
        if rec.landmarks is None:
            raise SettingsError(f"recording {rec.name!r} has no landmark map")
        number = rec.metadata.get("robot")
        if not isinstance(number, int) or number in seen:
            raise SettingsError(f"recording {rec.name!r} needs a distinct integer metadata 'robot' number")
        seen.add(number)
    return recs


def _delayed(rec: Recording, lag: float) -> Recording:
    """``rec`` with its velocity commands acting ``lag`` [s] later."""
    if not lag:
        return rec
    moved = rec["velocity"]
    return replace(rec, streams={**rec.streams, "velocity": Stream(moved.t + lag, moved.fields)})


def _readings(stream: Stream):
    """(t (K,), id (K,), z (K, 2) [range, bearing]) of every reading, one per event or ragged."""
    t = stream.t if stream.offsets is None else np.repeat(stream.t, np.diff(stream.offsets))
    z = np.column_stack([np.asarray(stream["range"], float), np.asarray(stream["bearing"], float)])
    return t, np.asarray(stream["id"], dtype=np.int64), z


def _events(recs: list[Recording], use_robots: bool):
    """Every robot's commands and readings on the shared clock: (t, kind, robot, row), commands first at
    equal times."""
    parts = []
    for i, rec in enumerate(recs):
        streams = [(_COMMAND, rec["velocity"].t), (_LANDMARK, _readings(rec["landmarks"])[0])]
        if use_robots:
            streams.append((_ROBOT, _readings(rec["robots"])[0]))
        for kind, times in streams:
            parts.append(
                np.column_stack(
                    [times, np.full(len(times), kind), np.full(len(times), i), np.arange(len(times))]
                )
            )
    ev = np.concatenate(parts)
    ev = ev[np.lexsort((ev[:, 1], ev[:, 0]))]
    return ev[:, 0], ev[:, 1].astype(int), ev[:, 2].astype(int), ev[:, 3].astype(int)


def _start(rec: Recording, s: dict, t_obs, ids, z, R) -> tuple[float, Gaussian]:
    """(start time, pose belief) of one robot: its first fix from landmarks, or the truth."""
    if s["init"] == "truth":
        if rec.groundtruth is None:
            raise SettingsError(f"init=truth needs ground truth, and {rec.name!r} has none")
        t0 = max(float(rec.span[0]), float(rec.groundtruth.t[0]))
        return t0, Gaussian(
            rec.groundtruth.interpolate(np.array([t0])).planar[0], np.diag([1e-4, 1e-4, 1e-4])
        )
    R_fix = R + np.diag([0.05, 0.05 / 3.0]) ** 2  # the robot moves a little over the window
    fix = first_fix(
        t_obs,
        ids,
        z,
        rec.landmarks.ids,
        rec.landmarks.xy[:, :2],
        R_fix,
        s["init_window"],
        s["init_landmarks"],
        odometry=_odometry_at(rec, t_obs),
    )
    if fix is None:
        raise SettingsError(
            f"recording {rec.name!r}: no {s['init_window']} s window with readings of enough landmarks "
            "for a first fix (use init=truth or a longer init_window)"
        )
    return fix[1], fix[2]


def _prior(pose: Gaussian, s: dict) -> Gaussian:
    """The block prior: the pose and, with calibration, unit scales and no turn-rate error."""
    if not s["calibrate"]:
        return pose
    cov = np.zeros((6, 6))
    cov[:3, :3] = pose.cov
    sv, sw = s["scale_prior_std"]
    cov[3:, 3:] = np.diag([sv * sv, sw * sw, s["bias_std"] ** 2])
    return Gaussian(np.concatenate([pose.mean, [1.0, 1.0, 0.0]]), cov)


def _odometry_at(rec: Recording, t: np.ndarray) -> np.ndarray:
    """Poses (K, 3) at times ``t`` dead-reckoned from the held commands in an arbitrary start frame."""
    cmd = rec["velocity"]
    if len(t) == 0 or len(cmd) == 0:
        return np.zeros((len(t), 3))
    tc = np.append(cmd.t, max(float(cmd.t[-1]), float(np.max(t))))
    u = velocity_increment(cmd["v"], cmd["omega"], np.diff(tc))
    poses = dead_reckon(_UNICYCLE, np.zeros(3), np.zeros((3, 3)), u).poses
    heading = np.unwrap(poses[:, 2])
    return np.column_stack(
        [np.interp(t, tc, poses[:, 0]), np.interp(t, tc, poses[:, 1]), np.interp(t, tc, heading)]
    )


PIPELINE = Pipeline(
    "cooperative-localization",
    "One EKF over all robots' poses: own commands, landmark readings and the robots' readings of each other",
    settings=SETTINGS,
    run=run,
    joint=True,
)
