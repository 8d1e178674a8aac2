"""The localization filters' health monitor and fault injection, one wiring for EKF, UKF, PF and grid.

``HEALTH`` are the monitor's settings (``locmap.localization.health``: a windowed NIS test, ``nis_test``,
and a run of ``relocalize_after`` readings outside the gate), ``FAULTS`` the injected faults, all seeded
by the run's generator and timed in seconds after the recording's first event:

- ``kidnap``: at ``kidnap_at`` the estimate is displaced by ``kidnap_shift`` = [d m, a deg], d in a random
  direction of the robot's frame and a turn of +-a. For the filter this is a kidnapping: a robot carried off
  by a rigid motion that its odometry does not see leaves the estimate displaced from it by the inverse of
  that motion, and the commands move both alike from then on.
- ``blackout``: [t, duration] no landmark readings.
- ``wrong_ids``: [t, duration] every landmark reading carries the id of another landmark, drawn at random.

``Watch`` runs the monitor over a filter's readings and relocalizes on an alarm by the consensus fix of the
last ``relocalize_window`` seconds of readings (``locmap.localization.ekf.relocalization``, as the EKF's
first fix) once it determines x, y to ``relocalize_std``, or to ``relocalize_wide_std`` once the alarm has
lasted ``nis_window`` seconds: far or few landmarks fix a position to 1.5-4 m only (MR.CLAM Dataset7 robot
1 at 300-330 s), and a filter reset to that spread recovers, where one sure of a wrong pose does not.
Its ``metrics`` go to metrics.json with the times of alarms, relocalizations and faults; its ``scoring``
lets the scorer score the alarms against the truth (``locmap.evaluation.scoring.health_scores``: every
interval of error above 1 m for over 10 s flagged within 10 s of its start; the recovery time of each
fault).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..data.recording import Recording, Stream
from ..estimation.gating import chi2_threshold
from ..estimation.gaussian import Gaussian
from ..geometry.angles import wrap
from ..localization.ekf import command_odometry, fix_noise, relocalization
from ..localization.health import HealthMonitor, pose_nis
from .base import Setting
from .kinds import FLAG, POSITIVE, Number, Vector

__all__ = ["FAULTS", "HEALTH", "Faults", "Watch", "displaced", "inject_faults", "total_noise"]

_WINDOW = Vector(2, ge=0.0)
HEALTH = (
    Setting("nis_test", True, "", "health monitor: the windowed NIS test flags divergence too", FLAG),
    Setting("nis_window", 5.0, "s", "readings of the windowed NIS test lie within this window", POSITIVE),
    Setting(
        "nis_alarm", 0.999, "", "chi-square probability of the windowed NIS test", Number(gt=0.0, lt=1.0)
    ),
    Setting(
        "relocalize_wide_std",
        3.0,
        "m",
        "an alarm on for longer than nis_window takes a consensus fix that determines x, y to this std",
        POSITIVE,
    ),
)
FAULTS = (
    Setting("kidnap_at", None, "s", "fault injection: kidnap this long after the start", Number(ge=0.0)),
    Setting("kidnap_shift", [1.0, 90.0], "m, deg", "the kidnapping's distance and turn", _WINDOW),
    Setting("blackout", None, "s", "fault injection: [start, duration] without readings", _WINDOW),
    Setting("wrong_ids", None, "s", "fault injection: [start, duration] of wrong landmark ids", _WINDOW),
)


@dataclass(frozen=True)
class Faults:
    """The faults injected: (name, start [s], end [s]) each, and the kidnapping's relative pose (3,)."""

    events: list[tuple[str, float, float]] = field(default_factory=list)
    kidnap_time: float | None = None
    kidnap_pose: np.ndarray | None = None


def inject_faults(rec: Recording, s: dict, rng: np.random.Generator) -> tuple[Recording, Faults]:
    """``rec`` with the blackout and the wrong ids of the settings ``s`` in its landmarks stream, and the
    faults (module docstring); ``rec`` itself when none is set."""
    t0 = float(rec.span[0])
    events, stream = [], rec["landmarks"] if "landmarks" in rec else None
    if s.get("wrong_ids") is not None and stream is not None:
        a, b = t0 + s["wrong_ids"][0], t0 + sum(s["wrong_ids"])
        stream = _wrong_ids(stream, rec.landmarks.ids, a, b, rng)
        events.append(("wrong_ids", a, b))
    if s.get("blackout") is not None and stream is not None:
        a, b = t0 + s["blackout"][0], t0 + sum(s["blackout"])
        stream = stream.select((stream.t < a) | (stream.t >= b))
        events.append(("blackout", a, b))
    kidnap = None
    if s.get("kidnap_at") is not None:
        d, turn = s["kidnap_shift"][0], math.radians(s["kidnap_shift"][1])
        angle = rng.uniform(-math.pi, math.pi)
        kidnap = np.array([d * math.cos(angle), d * math.sin(angle), turn * rng.choice([-1.0, 1.0])])
        events.append(("kidnap", t0 + s["kidnap_at"], t0 + s["kidnap_at"]))
    if stream is not None and stream is not rec.streams.get("landmarks"):
        rec = replace(rec, streams={**rec.streams, "landmarks": stream})
    kidnap_time = t0 + s["kidnap_at"] if kidnap is not None else None
    return rec, Faults(events, kidnap_time, kidnap)


def _wrong_ids(stream: Stream, ids: np.ndarray, a: float, b: float, rng) -> Stream:
    """``stream`` with the id of every reading in [a, b) replaced by another of ``ids``, each of the others
    equally likely."""
    ragged = stream.offsets is not None
    t = np.repeat(stream.t, np.diff(stream.offsets)) if ragged else stream.t
    fields = stream.ragged if ragged else stream.fields
    new = np.asarray(fields["id"]).copy()
    k = np.flatnonzero((t >= a) & (t < b))
    if len(ids) > 1 and len(k):
        row = {int(i): n for n, i in enumerate(ids.tolist())}
        own = np.array([row.get(int(i), len(ids)) for i in new[k]])
        draw = rng.integers(0, len(ids) - 1, len(k))
        new[k] = ids[draw + (draw >= own)]
    if ragged:
        return Stream(stream.t, stream.fields, {**stream.ragged, "id": new}, stream.offsets)
    return Stream(stream.t, {**stream.fields, "id": new})


def total_noise(s: dict) -> np.ndarray:
    """The readings' noise (2, 2) with the correlated range errors of the settings ``s`` (``range_std``,
    ``range_error_std``, ``range_common_std``, ``bearing_std``) taken as white: a closed-form fix's and the
    health monitor's."""
    var_r = s["range_std"] ** 2 + s["range_error_std"] ** 2 + s["range_common_std"] ** 2
    return np.diag([var_r, s["bearing_std"] ** 2])


def displaced(pose: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Poses (..., 3) composed with the relative pose ``shift`` [dx, dy, dtheta] in their own frames."""
    pose = np.asarray(pose, dtype=float)
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    out = pose.copy()
    out[..., 0] += c * shift[0] - s * shift[1]
    out[..., 1] += s * shift[0] + c * shift[1]
    out[..., 2] = wrap(pose[..., 2] + shift[2])
    return out


class Watch:
    """The monitor, the relocalizer and the kidnapping of one filter run (module docstring).

    ``R`` (2, 2) is the readings' noise for the NIS test; ``odometry`` (K, 3) the dead-reckoned poses at
    the readings ``t``, ``ids``, ``z`` (flat, time order) for the consensus fix, or None (no relocalization).
    """

    def __init__(
        self, rec: Recording, s: dict, faults: Faults, R: np.ndarray, readings, odometry, scales=None
    ):
        self.faults, self.R, self.t_start = faults, R, float(rec.span[0])
        p_alarm = s["nis_alarm"] if s["nis_test"] else None
        gate = min(s.get("gate", 0.99), 1.0 - 1e-12)
        self.monitor = HealthMonitor(s["nis_window"], p_alarm, s["relocalize_after"], gate)
        self.t, self.ids, self.z = readings
        self.odometry, self.scales = odometry, scales or {}
        lm = rec.landmarks
        R_fix = fix_noise(R[0, 0], R[1, 1])
        self.fix_args = (lm.ids, lm.xy[:, :2], R_fix, s["relocalize_window"], s["init_landmarks"])
        self.max_std = (s["relocalize_std"], max(s["relocalize_std"], s["relocalize_wide_std"]))
        self.kidnapped = False

    @classmethod
    def of(cls, rec: Recording, s: dict, faults: Faults, R: np.ndarray, readings, scales=None) -> Watch:
        """A Watch whose fixes carry the readings by the recording's velocity commands (none without)."""
        odometry = None
        if "velocity" in rec:
            cmd = rec["velocity"]
            odometry = command_odometry(cmd.t, cmd["v"], cmd["omega"], readings[0])
        return cls(rec, s, faults, R, readings, odometry, scales)

    def kidnap_due(self, t: float) -> np.ndarray | None:
        """The kidnapping's relative pose the first time ``t`` reaches its time, else None."""
        f = self.faults
        if self.kidnapped or f.kidnap_time is None or t < f.kidnap_time:
            return None
        self.kidnapped = True
        return f.kidnap_pose

    def nis(self, mean, cov, landmark_xy, z) -> float:
        """A reading's NIS against the pose belief (``pose_nis``), taken before its update."""
        return pose_nis(mean, cov, landmark_xy, z, self.R)

    def reading(self, t: float, nis: float, outside: bool | None = None) -> bool:
        """Tell the monitor of a reading at ``t`` (``outside``: the filter's own gate refused it; None: its
        NIS beyond the gate); whether an alarm is on."""
        return self.monitor.observe(t, nis, outside)

    def relocalize(self, t: float, j: int | None = None, belief: Gaussian | None = None) -> Gaussian | None:
        """The consensus fix at reading ``j`` (None: the last at or before ``t``) if it is good enough, else
        None; the monitor is told when one is taken. A fix only within ``relocalize_wide_std`` must also
        contradict the pose ``belief`` (x, y, theta) where one is given: their difference beyond the 0.999
        chi-square(3) bound of the two covariances; else the belief stands."""
        if self.odometry is None or not self.monitor.alarming:
            return None
        j = int(np.searchsorted(self.t, t, side="right")) - 1 if j is None else j
        if j < 0:
            return None
        fix = relocalization(self.t, self.ids, self.z, *self.fix_args, self.odometry, j, **self.scales)
        if fix is None:
            return None
        std = math.sqrt(max(np.diag(fix.cov)[:2]))
        wide = std > self.max_std[0]
        if std > self.max_std[int(t - self.monitor.alarms[-1][0] > self.monitor.window)]:
            return None
        if wide and belief is not None:
            d = fix.mean - belief.mean[:3]
            d[2] = wrap(d[2])
            if d @ np.linalg.solve(fix.cov + belief.cov[:3, :3], d) <= chi2_threshold(0.999, 3):
                return None
        self.monitor.relocalized(t)
        return fix

    def metrics(self, t_end: float) -> dict:
        """The monitor's counts and times [s] (``HealthMonitor.summary``), the faults injected and
        ``health_clock_start``, the recording's first event, from which the fault settings count."""
        out = {"health_clock_start": self.t_start, **self.monitor.summary(t_end)}
        out["faults"] = [{"fault": n, "t0": a, "t1": b} for n, a, b in self.faults.events]
        return out

    def scoring(self, t_end: float) -> dict:
        """What the scorer needs: the alarms [[t0, t1], ...] and the faults [[name, t0, t1], ...]."""
        alarms = self.monitor.intervals(t_end)
        return {"health": {"alarms": alarms, "faults": [list(e) for e in self.faults.events]}}
