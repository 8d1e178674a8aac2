"""cooperative-localization: one centralized EKF over all robots, with their readings of one another.

The state stacks one block per robot. With ``calibrate`` a block is the single-robot filter's state of
``locmap.localization.calibration`` (pose, command calibration, range-bearing sensor calibration and each
landmark's correlated range error: ``STATE_LABELS + SENSOR_LABELS + e_1..e_M``), moved by its
``AugmentedStep`` and corrected by its ``CalibratedReading``; without, a block is the pose ``[x, y, theta]``
moved by the ``Unicycle`` and read by ``RangeBearing``. The input noise of the commanded increments is
``Unicycle.input_noise`` (``alpha``), the commands are delayed by ``lag``. Each robot's block moves by its own
held velocity commands; its landmark readings (``landmarks`` stream) update it; its readings of another robot
(``robots`` stream: id = the observed robot's number, range, bearing) update both blocks through
h = range and bearing of robot j's position p_j seen from robot i's pose, whose Jacobian, nonzero on block i
and on p_j, carries the correction to both and correlates them. Every update passes the NIS chi-square gate.

The robots share one clock. The prediction of a block involves no other block, so it runs in place on the
block's rows and columns of P (F_b P_b: , P_:b F_b^T, + G U G^T + Q on the block), lazily: a block is advanced
to a time only when one of its readings, a reading of it, a new command or an estimate epoch needs it there.
An update touches the states its Jacobian is nonzero on: P H^T = P[:, idx] H_idx^T, O(n) per reading for
S, O(n^2) for P -= K S K^T. A robot enters the filter at its own first closed-form fix from landmarks
(``localization.ekf.first_fix``, as ``ekf-localization`` starts), uncorrelated with the others; readings of a
robot not yet started are skipped and counted. After ``relocalize_after`` landmark readings of a robot gated
out in a row its pose is reset to a closed-form fix of the last ``relocalize_window`` seconds (as
``ekf-localization`` does), if the fix determines the position to ``relocalize_std``. Estimates: every
robot at each multiple of ``epoch`` on the shared clock, and a robot after each of its updates.
"""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from ..errors import SettingsError
from ..estimation.gaussian import Gaussian
from ..localization.calibration import (
    SENSOR_LABELS,
    STATE_LABELS,
    CommandCalibration,
    calibration_prior,
)
from ..localization.cooperative import JointFilter, RobotModels
from ..localization.ekf import command_odometry, fix_noise, relocalization
from . import ekf_localization
from .base import Pipeline, Result, Setting
from .defaults import LOCALIZATION, SINGLE_ROBOT, sensor_calibration, without
from .kinds import FLAG, POSITIVE
from .odometry import delayed
from .readings import flat_readings

__all__ = ["PIPELINE", "SETTINGS", "run"]

# the single-robot filter's settings, with the same defaults (each robot's block is that filter's state),
# plus the robots' readings of each other
SETTINGS = (
    *without(LOCALIZATION, *SINGLE_ROBOT),
    Setting(
        "robot_range_std",
        0.3,
        "m",
        "range noise of a reading of another robot (white, covers its drift)",
        POSITIVE,
    ),
    Setting(
        "robot_bearing_std", 0.05, "rad", "bearing noise of a reading of another robot (likewise)", POSITIVE
    ),
    Setting(
        "use_robots", True, "", "use the robots' readings of each other (false: independent filters)", FLAG
    ),
)

_COMMAND, _LANDMARK, _ROBOT = 0, 1, 2
_COUNTERS = (
    "used",
    "gated_out",
    "unknown_id",
    "before_fix",
    "robot_used",
    "robot_gated_out",
    "robot_not_started",
    "robot_unknown_id",
    "relocalized",
)


def run(recordings: list[Recording], settings: dict, rng: np.random.Generator, progress) -> list[Result]:
    """One Result per Recording (robot), in order, from the joint filter over all of them."""
    s = settings
    logged = _checked_recordings(recordings)
    readings = [flat_readings(rec["landmarks"]) for rec in logged]
    R_fix = fix_noise(s["range_std"] ** 2, s["bearing_std"] ** 2)
    odometry = [_odometry(rec, obs[0]) for rec, obs in zip(logged, readings, strict=True)]
    starts = [
        ekf_localization.first_pose(rec, s, *obs, odo, R_fix)
        for rec, obs, odo in zip(logged, readings, odometry, strict=True)
    ]
    recs = [delayed(rec, "velocity", s["lag"]) for rec in logged]
    j = _Joint(recs, s, readings, odometry, starts, R_fix)
    t, kind, robot, index = _events(recs, s["use_robots"])
    for k in progress(range(len(t)), total=len(t), desc="cooperative"):
        tk = float(t[k])
        j.advance(tk)
        i, row = int(robot[k]), int(index[k])
        if kind[k] == _COMMAND:
            j.filt.command(i, tk, j.commands[i][row])
        elif not j.filt.active[i] or tk <= starts[i][0]:
            j.counters[i]["before_fix"] += 1
        elif kind[k] == _LANDMARK:
            j.landmark(i, row, tk)
        else:
            j.robot(i, row, tk)
    j.filt.epoch(float(t[-1]))
    return [_result(j.filt, i, j.counters[i], starts[i][0], s["calibrate"]) for i in range(len(recs))]


class _Joint:
    """The loop's state: the joint filter, the robots not yet started, the next epoch, the counters."""

    def __init__(self, recs, s: dict, readings, odometry, starts, R_fix):
        self.recs, self.s, self.readings, self.odometry, self.starts = recs, s, readings, odometry, starts
        self.R = np.diag([s["range_std"] ** 2, s["bearing_std"] ** 2])
        self.R_fix = R_fix
        self.number = {int(rec.metadata["robot"]): i for i, rec in enumerate(recs)}
        self.rows = [rec.landmarks.index(obs[1]) for rec, obs in zip(recs, readings, strict=True)]
        self.R_robot = np.diag([s["robot_range_std"] ** 2, s["robot_bearing_std"] ** 2])
        kit = _models(s)
        self.priors = [
            _prior(pose, s, kit, len(rec.landmarks)) for (_, pose), rec in zip(starts, recs, strict=True)
        ]
        self.filt = JointFilter([p.dim for p in self.priors], kit, s["alpha"])
        self.commands = [np.column_stack([rec["velocity"]["v"], rec["velocity"]["omega"]]) for rec in recs]
        self.sightings = [flat_readings(rec["robots"]) for rec in recs]
        self.gate = None if s["gate"] >= 1 else s["gate"]
        self.counters = [dict.fromkeys(_COUNTERS, 0) for _ in recs]
        self.streak = [0] * len(recs)
        # not started, by start time; epochs at multiples of the epoch
        self.pending = list(np.argsort([start[0] for start in starts], kind="stable"))
        self.tick = int(np.ceil(min(start[0] for start in starts) / s["epoch"]))
        self.due = self.tick * s["epoch"]

    def advance(self, tk: float) -> None:
        """Start the robots whose start is due and record the epochs up to ``tk``, in time order."""
        starts, pending = self.starts, self.pending
        while (pending and starts[pending[0]][0] <= tk) or self.due < tk:
            first = starts[pending[0]][0] if pending else np.inf
            if first <= tk and (first <= self.due or self.due >= tk):
                i = int(pending.pop(0))
                self.filt.start(i, first, self.priors[i])
            else:
                self.filt.epoch(self.due)
                self.tick += 1
                self.due = self.tick * self.s["epoch"]

    def landmark(self, i: int, j: int, tk: float) -> None:
        """Robot ``i``'s landmark reading ``j``; relocalize after ``relocalize_after`` gated out in a row."""
        s, counters, rec = self.s, self.counters[i], self.recs[i]
        row = int(self.rows[i][j])
        if row < 0:
            counters["unknown_id"] += 1
            return
        xy = rec.landmarks.xy[row, :2]
        used = self.filt.observe_landmark(i, tk, xy, row, self.readings[i][2][j], self.R, self.gate)
        counters["used" if used else "gated_out"] += 1
        self.streak[i] = 0 if used else self.streak[i] + 1
        if s["relocalize_after"] and self.streak[i] >= s["relocalize_after"]:
            lm = (rec.landmarks.ids, rec.landmarks.xy[:, :2], self.R_fix)
            args = (*lm, s["relocalize_window"], s["init_landmarks"], self.odometry[i], j)
            fix = relocalization(*self.readings[i], *args, **ekf_localization.fix_scales(s))
            if fix is not None and np.sqrt(np.max(np.diag(fix.cov)[:2])) <= s["relocalize_std"]:
                self.filt.reset_pose(i, tk, fix)
                counters["relocalized"] += 1
                self.streak[i] = 0

    def robot(self, i: int, j: int, tk: float) -> None:
        """Robot ``i``'s reading ``j`` of another robot."""
        _, ids, z = self.sightings[i]
        target = self.number.get(int(ids[j]), -1)
        if target < 0 or target == i:
            self.counters[i]["robot_unknown_id"] += 1
        elif not self.filt.active[target]:
            self.counters[i]["robot_not_started"] += 1
        else:
            used = self.filt.observe_robot(i, target, tk, z[j], self.R_robot, self.gate)
            self.counters[i]["robot_used" if used else "robot_gated_out"] += 1


def _models(s: dict) -> RobotModels:
    """The robot blocks' models from the settings."""
    if not s["calibrate"]:
        return RobotModels()
    command = CommandCalibration(tuple(s["scale_walk"]), s["bias_std"], s["bias_tau"])
    return RobotModels(command, sensor_calibration(s))


def _result(filt: JointFilter, i: int, counters: dict, t0: float, calibrate: bool) -> Result:
    rec = filt.records[i]
    t = np.array([r[0] for r in rec])
    means = np.stack([r[1][:3] for r in rec])
    covs = np.stack([r[2] for r in rec])
    extra = {"start_time": t0}
    if calibrate:
        final = rec[-1][1]
        labels = STATE_LABELS + SENSOR_LABELS
        extra.update({f"final_{k}": float(final[m]) for m, k in enumerate(labels) if m >= 3})
    return Result(t, means, covs, counters=counters, extra_metrics=extra)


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


def _events(recs: list[Recording], use_robots: bool):
    """Every robot's commands and readings on the shared clock: (t, kind, robot, row), commands first at
    equal times."""
    parts = []
    for i, rec in enumerate(recs):
        streams = [(_COMMAND, rec["velocity"].t), (_LANDMARK, flat_readings(rec["landmarks"])[0])]
        if use_robots:
            streams.append((_ROBOT, flat_readings(rec["robots"])[0]))
        for kind, times in streams:
            parts.append(
                np.column_stack(
                    [times, np.full(len(times), kind), np.full(len(times), i), np.arange(len(times))]
                )
            )
    ev = np.concatenate(parts)
    ev = ev[np.lexsort((ev[:, 1], ev[:, 0]))]
    return ev[:, 0], ev[:, 1].astype(int), ev[:, 2].astype(int), ev[:, 3].astype(int)


def _prior(pose: Gaussian, s: dict, models: RobotModels, n_landmarks: int) -> Gaussian:
    """A block's prior: the pose and, calibrated, its calibration states (``calibration_prior``)."""
    if not models.calibrated:
        return pose
    priors = (s["scale_prior_std"], s["bias_std"], s["slowdown_prior"], s["spin_scale_prior"])
    return calibration_prior(pose, models.sensor, n_landmarks, *priors)


def _odometry(rec: Recording, t: np.ndarray) -> np.ndarray:
    cmd = rec["velocity"]
    return command_odometry(cmd.t, cmd["v"], cmd["omega"], t)


PIPELINE = Pipeline(
    "cooperative-localization",
    "One EKF over all robots' poses: own commands, landmark readings and the robots' readings of each other",
    settings=SETTINGS,
    run=run,
    joint=True,
)
