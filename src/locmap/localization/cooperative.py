"""Cooperative localization: one centralized EKF over several robots' calibrated states, updated with landmark
readings and with the robots' range-bearing readings of each other.

Each robot has a block of the joint state, the single-robot calibrated filter's (pose, command and sensor
calibration states of ``localization.calibration``), with its own clock and held command. A block is predicted
in place when something needs it; an update touches only the states its reading depends on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..estimation import partitioned
from ..estimation.gaussian import Gaussian
from ..geometry.angles import wrap
from ..models.motion import Unicycle, velocity_increment
from ..models.sensors import RangeBearing
from .calibration import AugmentedStep, CalibratedReading, CommandCalibration, SensorCalibration

__all__ = ["JointFilter", "PointReading", "RobotModels", "RobotReading"]

_SENSOR = RangeBearing()
_POSE = np.arange(3)
_UNICYCLE = Unicycle()


@dataclass(frozen=True)
class RobotModels:
    """The models of one robot's block: with ``command`` and ``sensor`` calibrations the single-robot
    calibrated filter's (``AugmentedStep``, ``CalibratedReading``), without them the pose's (``Unicycle``,
    ``RangeBearing``)."""

    command: CommandCalibration | None = None
    sensor: SensorCalibration | None = None

    @property
    def calibrated(self) -> bool:
        return self.command is not None

    def motion(self, dt: float, n: int):
        """(model, Q) of a step of ``dt`` [s] of an ``n``-state block."""
        if not self.calibrated:
            return _UNICYCLE, None
        step = AugmentedStep(self.command, self.sensor, dt)
        return step, step.Q(n)

    def landmark(self, xy, row: int):
        """(model, states): the reading model of the landmark at ``xy`` (row ``row`` of the map) as a model
        of the block's states ``states`` it depends on."""
        if not self.calibrated:
            return PointReading(xy), _POSE
        reading = CalibratedReading(np.asarray(xy, dtype=float), row)
        return reading.local, reading.states


class JointFilter:
    """The centralized belief x ``(n,)``, P ``(n, n)`` over robot blocks of sizes ``sizes``, each with its
    own clock, held command and record of estimates; ``models`` a ``RobotModels``, ``alpha`` the input noise
    of ``Unicycle.input_noise``."""

    def __init__(self, sizes, models: RobotModels, alpha):
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        n = int(self.offsets[-1])
        self.models, self.alpha = models, tuple(alpha)
        self.x, self.P = np.zeros(n), np.eye(n)
        self.active = np.zeros(len(sizes), dtype=bool)
        self.time = np.full(len(sizes), -np.inf)
        self.held: list = [None] * len(sizes)
        self.records: list[list[tuple[float, np.ndarray, np.ndarray]]] = [[] for _ in sizes]

    def block(self, i: int) -> slice:
        return slice(int(self.offsets[i]), int(self.offsets[i + 1]))

    def start(self, i: int, t: float, prior: Gaussian) -> None:
        """Start robot ``i`` at time ``t`` with belief ``prior`` over its block, uncorrelated with others."""
        b = self.block(i)
        self.x[b] = prior.mean
        self.P[b, :] = 0.0
        self.P[:, b] = 0.0
        self.P[b, b] = prior.cov
        self.active[i], self.time[i] = True, t
        self._record(i, t)

    def reset_pose(self, i: int, t: float, pose: Gaussian) -> None:
        """Relocalize robot ``i`` at ``t``: its pose becomes ``pose``, uncorrelated with every other state."""
        o = int(self.offsets[i])
        self.x[o : o + 3] = pose.mean
        self.P[o : o + 3, :] = 0.0
        self.P[:, o : o + 3] = 0.0
        self.P[o : o + 3, o : o + 3] = pose.cov
        self._record(i, t)

    def command(self, i: int, t: float, u) -> None:
        """Robot ``i``'s new held command ``u`` [v, omega] from time ``t`` on."""
        if self.active[i]:
            self.advance(i, t)
        self.held[i] = np.asarray(u, dtype=float)

    def advance(self, i: int, t: float) -> None:
        """Move robot ``i``'s block to time ``t`` under its held command (no motion before the first), in
        place on its rows and columns: (12.39) with F = blockdiag(I, F_b, I)."""
        dt = t - self.time[i]
        if dt > 0.0 and self.held[i] is not None:
            b = self.block(i)
            u = velocity_increment(self.held[i][0], self.held[i][1], dt)
            U = _UNICYCLE.input_noise(u, self.alpha)
            model, Q = self.models.motion(dt, b.stop - b.start)
            partitioned.predict(self.x, self.P, b, model, u, U, Q)
        self.time[i] = max(self.time[i], t)

    def observe_landmark(self, i: int, t: float, xy, row: int, z, R, gate) -> bool:
        """Update with robot ``i``'s reading ``z`` [r, b] of the landmark at ``xy`` (map row ``row``) at
        ``t``; True if the gate accepted it."""
        self.advance(i, t)
        model, states = self.models.landmark(xy, row)
        return self._update(model, self.offsets[i] + states, z, R, gate, (i,), t)

    def observe_robot(self, i: int, j: int, t: float, z, R, gate) -> bool:
        """Update with robot ``i``'s reading ``z`` [r, b] of robot ``j``'s position at ``t``; True: used."""
        self.advance(i, t)
        self.advance(j, t)
        o_i, o_j = int(self.offsets[i]), int(self.offsets[j])
        idx = np.array([o_i, o_i + 1, o_i + 2, o_j, o_j + 1])
        return self._update(_ROBOT_READING, idx, z, R, gate, (i, j), t)

    def epoch(self, t: float) -> None:
        """Advance every started robot to ``t`` and record it."""
        for i in np.flatnonzero(self.active):
            self.advance(int(i), t)
            self._record(int(i), t)

    def _update(self, model, idx, z, R, gate, robots, t) -> bool:
        """(12.26)-(12.30) with H nonzero on the states ``idx`` only (``locmap.estimation.partitioned``)."""
        info = partitioned.update(self.x, self.P, idx, z, model, R, gate, normalize=self._wrap_headings)
        if not info.accepted:
            return False
        for i in robots:
            self._record(i, t)
        return True

    def _wrap_headings(self, x) -> np.ndarray:
        x = x.copy()
        heading = self.offsets[:-1] + 2
        x[heading] = wrap(x[heading])
        return x

    def _record(self, i: int, t: float) -> None:
        b = self.block(i)
        entry = (t, self.x[b].copy(), self.P[b.start : b.start + 3, b.start : b.start + 3].copy())
        if self.records[i] and self.records[i][-1][0] == t:
            self.records[i][-1] = entry
        else:
            self.records[i].append(entry)


@dataclass(frozen=True)
class PointReading:
    """Range and bearing of the fixed point ``xy`` [x, y] from the pose x[:3] (world frame; m, rad)."""

    xy: np.ndarray

    def h(self, x) -> np.ndarray:
        return _SENSOR.h(x[:3], self.xy)

    def jacobian(self, x) -> np.ndarray:
        return _SENSOR.jacobians(x[:3], self.xy)[0]

    def residual(self, z, zhat) -> np.ndarray:
        return _SENSOR.residual(z, zhat)


@dataclass(frozen=True)
class RobotReading:
    """Range and bearing of robot j's position from robot i's pose, on the sub-state [block_i (n_i), p_j (2)]
    (world frame; m, rad). The landmark sensor's calibration is not applied: robot readings have their own
    white noise. On MR.CLAM 7 their errors against Vicon have a median of 0.04 m and a robust std of 0.08 m
    in range, 0.008 rad in bearing, but they persist over many readings of the same pair, so the defaults
    (0.3 m, 0.05 rad) are wider: with 0.15 m and 0.02 rad the joint filter is overconfident (mean NEES 9)."""

    n_i: int

    def h(self, xs) -> np.ndarray:
        return _SENSOR.h(xs[:3], xs[self.n_i : self.n_i + 2])

    def jacobian(self, xs) -> np.ndarray:
        H_r, H_l = _SENSOR.jacobians(xs[:3], xs[self.n_i : self.n_i + 2])
        H = np.zeros((2, self.n_i + 2))
        H[:, :3], H[:, self.n_i :] = H_r, H_l
        return H

    def residual(self, z, zhat) -> np.ndarray:
        return _SENSOR.residual(z, zhat)


_ROBOT_READING = RobotReading(3)  # on [pose_i, p_j]: robot readings depend on nothing else
