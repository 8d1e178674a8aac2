"""A localization filter's health from its readings alone: divergence flagged without ground truth.

Every reading of a known landmark gets its NIS against the filter's pose belief before the update
(``pose_nis``: nu^T S^-1 nu with nu = z - h(x_mean), S = H P H^T + R, the innovation test of Bar-Shalom,
Li and Kirubarajan 5.4), whatever the filter (EKF, UKF, particles, grid: each gives its pose mean and
covariance). ``HealthMonitor`` raises an alarm when

- the readings of the last ``window`` seconds (at least ``min_readings``) fail the windowed NIS test: their
  NIS summed exceeds the chi-square quantile at ``p_alarm`` of n x dof degrees of freedom (a consistent
  filter's sum is chi-square(n dof); 5.4.2; ``p_alarm`` None or 0: no windowed test), each NIS clipped at
  the gate's quantile so that no single outlier raises an alarm (the test then errs on the safe side), or
- ``gated_run`` readings in a row lie outside the validation gate (chi-square at ``gate`` of dof; 0: never).

The alarm holds (``alarming``) until the filter is relocalized (``relocalized``: the readings before it no
longer describe the belief) or the last ``window`` seconds pass the test again with the last reading inside
the gate. The alarms' start and end times and the relocalizations are kept for the metrics (``summary``).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..estimation.gating import chi2_threshold
from ..geometry.angles import wrap

__all__ = ["HealthMonitor", "pose_nis"]


def pose_nis(
    mean: np.ndarray, cov: np.ndarray, landmark_xy: np.ndarray, z: np.ndarray, R: np.ndarray
) -> float:
    """NIS of a range-bearing reading ``z`` = [r, b] [m, rad] of the landmark at ``landmark_xy`` (2,)
    against the pose belief ``mean`` [x, y, theta], ``cov`` (3, 3), with noise ``R`` (2, 2): the EKF's
    innovation test linearized at the mean: h(x) = [|d|, atan2(d_y, d_x) - theta], d = landmark - position."""
    d = np.asarray(landmark_xy, dtype=float)[:2] - mean[:2]
    q = float(d @ d)
    r = math.sqrt(max(q, 1e-12))
    nu = np.array([z[0] - r, wrap(z[1] - (math.atan2(d[1], d[0]) - mean[2]))])
    H = np.array([[-d[0] / r, -d[1] / r, 0.0], [d[1] / max(q, 1e-12), -d[0] / max(q, 1e-12), -1.0]])
    S = H @ cov[:3, :3] @ H.T + R
    return float(nu @ np.linalg.solve(S, nu))


class HealthMonitor:
    """The windowed NIS test and the run of gated readings of the module docstring, over time."""

    def __init__(self, window=5.0, p_alarm=0.999, gated_run=5, gate=0.99, min_readings=10, dof=2):
        self.window, self.p_alarm, self.gated_run, self.min_readings = (
            window,
            p_alarm,
            gated_run,
            min_readings,
        )
        self.dof, self.gate_nis = dof, chi2_threshold(gate, dof)
        self.recent: deque[tuple[float, float]] = deque()
        self.run_length = 0
        self.alarms: list[list[float]] = []  # [start, end] (end None while it lasts)
        self.relocalizations: list[float] = []
        self.quantiles: dict[int, float] = {}

    @property
    def alarming(self) -> bool:
        return bool(self.alarms) and self.alarms[-1][1] is None

    def observe(self, t: float, nis: float, outside: bool | None = None) -> bool:
        """Take the NIS of a reading at ``t`` [s] and whether it fell outside the gate (None: its NIS beyond
        the gate's quantile; a filter with its own gate says); return whether an alarm is on after it."""
        self.recent.append((t, min(nis, self.gate_nis)))
        while self.recent and self.recent[0][0] < t - self.window:
            self.recent.popleft()
        outside = nis > self.gate_nis if outside is None else outside
        self.run_length = self.run_length + 1 if outside else 0
        failed = self.windowed_fails() or (self.gated_run > 0 and self.run_length >= self.gated_run)
        if failed and not self.alarming:
            self.alarms.append([t, None])
        elif self.alarming and not failed and not outside and len(self.recent) >= self.min_readings:
            self.alarms[-1][1] = t
        return self.alarming

    def windowed_fails(self) -> bool:
        """Whether the window's NIS sum exceeds its chi-square(n dof) quantile at ``p_alarm``."""
        n = len(self.recent)
        if not self.p_alarm or n < self.min_readings:
            return False
        if n not in self.quantiles:
            self.quantiles[n] = chi2_threshold(self.p_alarm, n * self.dof)
        return sum(v for _, v in self.recent) > self.quantiles[n]

    def relocalized(self, t: float) -> None:
        """The filter was reset at ``t`` [s]: the alarm ends, the window and the run start again."""
        self.relocalizations.append(t)
        if self.alarming:
            self.alarms[-1][1] = t
        self.recent.clear()
        self.run_length = 0

    def intervals(self, t_end: float) -> list[list[float]]:
        """The alarms as [start, end] [s], one still on ending at ``t_end``."""
        return [[a, t_end if b is None else b] for a, b in self.alarms]

    def summary(self, t_end: float) -> dict:
        """Counts and times for metrics.json: ``health_alarms``, ``health_alarm_times`` (starts),
        ``health_alarm_intervals``, ``relocalizations`` and ``relocalization_times`` [s]."""
        return {
            "health_alarms": len(self.alarms),
            "health_alarm_times": [float(a) for a, _ in self.alarms],
            "health_alarm_intervals": [[float(a), float(b)] for a, b in self.intervals(t_end)],
            "relocalizations": len(self.relocalizations),
            "relocalization_times": [float(t) for t in self.relocalizations],
        }
