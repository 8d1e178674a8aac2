"""ekf-localization: EKF against a known landmark map from odometry and range-bearing readings.

The recording needs an odometry stream and a ``landmarks`` stream (id, range, bearing, one reading per event
or ragged) with the map in ``rec.landmarks``. The filter (``CalibratedLocalizer``) moves at every reading
event and at fill-in epochs at most ``epoch`` apart. Held ``velocity`` commands (v, omega) move it by their
integrals, delayed by ``lag``, over each interval (``Commands``); any other stream (``odometry``: wheel
travels, encoder ticks, speed and steering, increments) through its drive model, as dead reckoning picks it,
with the drive's input noise (``k_wheel``, ``k_speed``, ``steering_std``, ``alpha``; ``DriveOdometry``).
With ``calibrate`` its state carries, estimated online without ground truth, the command calibration (speed
and turn-rate scales, the speed lost while turning, the turn scale in place, a correlated turn-rate error)
and the range-bearing sensor's (range scale, distortion across the field of view and offset, bearing bias, a
range error common to all landmarks and one per landmark, Gauss-Markov):
``locmap.localization.calibration``, whose docstrings give the MR.CLAM measurements behind each term (the
command calibration applies to velocity commands only).
Readings pass the NIS gate; after ``relocalize_after`` readings gated out in a row the pose is reset to a
closed-form fix of the last ``relocalize_window`` seconds if it determines the position to
``relocalize_std``. The filter starts
at the first closed-form fix from ``init_landmarks`` landmarks that determines the position to
``relocalize_std`` as well (``init=data``; ``locmap.localization.ekf.first_fix``: a consensus of the readings
of the last ``init_window`` seconds, robust to outliers) or at the true pose
(``init=truth``); ``smooth`` runs the RTS smoother over the run.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..data.recording import Recording
from ..errors import SettingsError
from ..estimation.gating import chi2_threshold
from ..estimation.gaussian import Gaussian
from ..localization.calibration import (
    SENSOR_LABELS,
    STATE_LABELS,
    CommandCalibration,
    SensorCalibration,
    calibration_prior,
)
from ..localization.ekf import (
    CalibratedLocalizer,
    command_odometry,
    fix_noise,
    smooth,
    start_pose,
)
from ..localization.lag import HeldCommands
from ..odometry.dead_reckoning import dead_reckon
from .base import Pipeline, Result
from .dead_reckoning import drive_inputs
from .defaults import LOCALIZATION
from .monitoring import FAULTS, HEALTH, Watch, displaced, inject_faults, total_noise
from .odometry import HELD, odometry_stream, walk
from .online import ONLINE, command_calibration, estimates_lag, online_sensor
from .readings import flat_index as flat_index_of
from .readings import flat_readings

__all__ = [
    "Commands",
    "DriveOdometry",
    "PIPELINE",
    "first_pose",
    "fix_scales",
    "run_localization",
]


def run_localization(estimator: str):
    """The pipeline function for ``estimator`` ("ekf" or "ukf")."""

    def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
        return _run(rec, settings, rng, progress, estimator)

    return run


def _run(rec, settings, rng, progress, estimator) -> Result:
    s = settings
    if s["smooth"] and estimator != "ekf":
        raise SettingsError("smooth=true needs the EKF's Jacobians: use ekf-localization")
    if rec.landmarks is None or "landmarks" not in rec:
        raise SettingsError(f"recording {rec.name!r} has no landmark map and landmark readings")
    stream = odometry_stream(rec, s["odometry"])
    if stream != "velocity" and estimator != "ekf":
        raise SettingsError(f"{estimator}-localization takes velocity commands, not a {stream} stream")
    rec, faults = inject_faults(rec, s, rng)
    t_obs, ids, z = flat_readings(rec["landmarks"])
    z = _with_outliers(z, s["outliers"], rng)
    command, sensor = _calibrations(s)
    commands = stream == "velocity"
    odometry = Commands(rec, s) if commands else DriveOdometry(rec, stream, s)
    dr = odometry.poses(t_obs)
    R = total_noise(s)
    t0, belief = _initial_belief(
        rec, s, t_obs, ids, z, dr, fix_noise(*np.diag(R)), sensor, stream == "velocity"
    )
    filt = _localizer(rec, s, belief, command, sensor, estimator, estimates_lag(s, commands))
    watch = Watch(rec, s, faults, R, (t_obs, ids, z), dr, fix_scales(s))
    events = rec["landmarks"].t
    t_end = max(odometry.t_end, float(events[-1]) if len(events) else -np.inf)
    times, event = odometry.grid(*_epochs(t0, t_end, events, s["epoch"]))
    move = odometry.mover(filt, times)
    filt.record(t0)
    flat_index, rows = flat_index_of(rec["landmarks"]), rec.landmarks.index(ids)
    for k in progress(range(1, len(times)), total=len(times) - 1, desc=rec.name):
        move(k)
        shift = watch.kidnap_due(times[k])
        if shift is not None:
            filt.x[:3] = displaced(filt.x[:3], shift)
        for j in flat_index[event[k]] if event[k] >= 0 else ():
            _observe(filt, watch, rec.landmarks.xy[rows[j], :2] if rows[j] >= 0 else None, j, (t_obs, ids, z))
        if k == len(times) - 1 or times[k + 1] > times[k]:  # one epoch per time
            filt.record(times[k])
    out = filt.run()
    counters = {**out.counters, "before_fix": int(np.sum(t_obs <= t0)), "skipped_barcodes": _skipped(rec)}
    counters.update(odometry.counters)
    return _result(out, s, t0, counters, commands, watch, filt)


def _observe(filt: CalibratedLocalizer, watch: Watch, xy, j: int, readings) -> None:
    """Reading ``j`` of ``readings`` (t, ids, z): its NIS against the pose belief for the monitor, the
    update, and the consensus fix when an alarm is on (``Watch``; an unknown landmark's, ``xy`` None, only
    counts)."""
    t, landmark_id, z = readings[0][j], readings[1][j], readings[2][j]
    nis = watch.nis(filt.x[:3], filt.P[:3, :3], xy, z) if xy is not None else None
    used = filt.observe(landmark_id, z)
    if nis is not None and watch.reading(t, nis, outside=used is False):
        fix = watch.relocalize(t, j, Gaussian(filt.x[:3], filt.P[:3, :3]))
        if fix is not None:
            filt.reset_pose(fix)


def _calibrations(s: dict) -> tuple[CommandCalibration, SensorCalibration]:
    """The command and sensor calibrations of the settings; without ``calibrate`` the extra states stay at
    their nominal values: a plain pose EKF."""
    if s["calibrate"]:
        return command_calibration(s), online_sensor(s)
    return CommandCalibration((0.0, 0.0), 0.0), SensorCalibration(0.0, 0.0, 0.0, 0.0, 0.0)


def _localizer(rec, s: dict, belief, command, sensor, estimator: str, lag: bool) -> CalibratedLocalizer:
    """The calibrated filter over ``rec``'s landmark map, started at ``belief``."""
    return CalibratedLocalizer(
        belief,
        rec.landmarks.ids,
        rec.landmarks.xy[:, :2],
        np.diag([s["range_std"] ** 2, s["bearing_std"] ** 2]),
        command,
        sensor,
        s["alpha"],
        gate=None if s["gate"] >= 1 else s["gate"],
        estimator=estimator,
        track_jacobians=s["smooth"],
        iterations=s["iterations"],
        lag=lag,
    )


def _result(out, s: dict, t0: float, counters: dict, commands: bool, watch: Watch, filt) -> Result:
    """The (smoothed) pose estimates, the NIS summary, the health monitor's record and the final
    calibration states (and lag)."""
    means, covs = smooth(out) if s["smooth"] else (out.means, out.covs)
    t_end = float(out.t[-1]) if len(out.t) else t0
    extra = {"start_time": t0, **_nis_summary(out.nis, s["gate"]), **watch.metrics(t_end)}
    if s["calibrate"]:
        labels = STATE_LABELS + SENSOR_LABELS
        first = 3 if commands else len(STATE_LABELS)  # a drive's odometry leaves k_v..k_s alone
        extra.update({f"final_{k}": float(out.means[-1, i]) for i, k in enumerate(labels) if i >= first})
    if filt.lag is not None:
        extra.update(final_lag=filt.lag, final_lag_std=float(np.sqrt(filt.P[-1, -1])))
    return Result(
        out.t,
        means[:, :3],
        covs[:, :3, :3],
        nis=np.asarray(out.nis),
        counters=counters,
        extra_metrics=extra,
        scoring=watch.scoring(t_end),
    )


class Commands:
    """Velocity commands (v, omega) held until the next, acting ``lag`` late: the calibrated command model's
    increments over any time grid (``CalibratedLocalizer.predict``)."""

    counters = {"odometry": "velocity"}

    def __init__(self, rec: Recording, s: dict):
        if "velocity" not in rec:
            raise SettingsError(f"recording {rec.name!r} has no velocity commands (a 'velocity' stream)")
        self.cmd, self.lag = rec["velocity"], s["lag"]
        self.t_end = float(self.cmd.t[-1])

    def poses(self, t) -> np.ndarray:
        """Dead-reckoned poses (K, 3) at times ``t`` (``command_odometry``)."""
        return command_odometry(self.cmd.t, self.cmd["v"], self.cmd["omega"], t)

    def grid(self, times, event):
        return times, event

    def mover(self, filt: CalibratedLocalizer, times):
        """The step into epoch k of ``times``: the held commands' increments over it, at the fixed ``lag``
        or, where the lag is a state, at its current estimate with their derivatives by it."""
        held = HeldCommands(self.cmd.t, self.cmd["v"], self.cmd["omega"])
        dt = np.diff(times)
        if filt.lag is None:
            ds, dth, _, _ = held.increments(times[:-1], times[1:], self.lag)
            return lambda k: filt.predict(ds[k - 1], dth[k - 1], dt[k - 1])

        def move(k: int) -> None:
            ds, dth, rate_s, rate_th = held.increments(times[k - 1], times[k], filt.lag)
            filt.predict(float(ds), float(dth), dt[k - 1], (float(rate_s), float(rate_th)))

        return move


class DriveOdometry:
    """Any other odometry stream through its drive model (``dead_reckoning.drive_inputs``: wheels and ticks
    the differential drive, speed and steering the Ackermann car or the tricycle, increments the unicycle),
    over any time grid: the grid is split at the stream's steps (``walk``), a held input keeps its value over
    each part of its step and an increment is shared in proportion to time; outside the steps the robot
    stands still."""

    def __init__(self, rec: Recording, stream: str, s: dict):
        steps = [st for st in walk(rec, stream) if st.u is not None]
        if steps and steps[0].dt == 0.0:  # the first increment covers the time since the recording began
            steps[0] = replace(steps[0], dt=steps[0].t - rec.span[0])
        steps = [st for st in steps if st.dt > 0]
        if not steps:
            raise SettingsError(f"recording {rec.name!r}: the {stream} stream holds no motion")
        self.rec, self.stream = rec, stream
        self.end = np.array([st.t for st in steps])
        self.dt = np.array([st.dt for st in steps])
        self.raw = np.array([st.u for st in steps], dtype=float)
        self.t_end = float(self.end[-1])
        self.settings = {
            **{k: s[k] for k in ("drive", "alpha", "k_wheel", "k_speed", "steering_std")},
            **dict.fromkeys(("calibrated", "wheel_base", "wheel_radius", "ticks_per_rev", "car")),
            "exact": True,
        }
        self.drive = drive_inputs(rec, stream, self.raw[:1], self.dt[:1], self.settings)[3]
        self.counters = {"odometry": stream, "drive": self.drive}

    def poses(self, t) -> np.ndarray:
        """Dead-reckoned poses (K, 3) at times ``t`` from the origin, heading continuous (``first_fix``)."""
        model, u, _, _ = drive_inputs(self.rec, self.stream, self.raw, self.dt, self.settings)
        path = dead_reckon(model, np.zeros(3), np.zeros((3, 3)), u).poses
        path[:, 2] = np.unwrap(path[:, 2])
        tt = np.concatenate([[self.end[0] - self.dt[0]], self.end])
        return np.column_stack([np.interp(t, tt, path[:, i]) for i in range(3)])

    def grid(self, times, event):
        """``times`` and their ``event`` indices with the steps' ends inside them added (event -1)."""
        ends = self.end[(self.end > times[0]) & (self.end < times[-1])]
        ends = ends[~np.isin(ends, times)]
        order = np.argsort(np.concatenate([times, ends]), kind="stable")
        return np.concatenate([times, ends])[order], np.concatenate([event, np.full(len(ends), -1)])[order]

    def mover(self, filt: CalibratedLocalizer, times):
        """The step into epoch k of ``times``: the part of the odometry step that covers it."""
        dt = np.diff(times)
        i = np.minimum(np.searchsorted(self.end, times[1:] - 1e-9), len(self.end) - 1)
        inside = (self.end[i] - self.dt[i] <= times[:-1] + 1e-9) & (times[1:] <= self.end[i] + 1e-9)
        share = np.where(inside, 1.0 if self.stream in HELD else dt / self.dt[i], 0.0)
        model, u, U, _ = drive_inputs(self.rec, self.stream, self.raw[i] * share[:, None], dt, self.settings)
        return lambda k: filt.predict_drive(model, u[k - 1], U[k - 1], dt[k - 1])


def _epochs(t0: float, t_end: float, events: np.ndarray, epoch: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (K,) from ``t0`` to ``t_end`` [s] at which the filter moves: each reading event after ``t0`` and
    fill-ins so that none lie more than ``epoch`` apart; with the index of the event at each (-1: none)."""
    k = np.flatnonzero(events > t0)
    marks = np.concatenate([[t0], events[k]])
    ev = np.concatenate([[-1], k])
    if t_end > marks[-1]:
        marks, ev = np.append(marks, t_end), np.append(ev, -1)
    gaps = np.diff(marks)
    reps = np.maximum(np.ceil(gaps / epoch - 1e-6).astype(int), 1)
    first = np.cumsum(reps) - reps
    j = np.arange(int(np.sum(reps))) - np.repeat(first, reps) + 1
    times = np.concatenate([marks[:1], np.repeat(marks[:-1], reps) + np.repeat(gaps / reps, reps) * j])
    index = np.full(len(times), -1)
    index[np.cumsum(reps)] = ev[1:]
    return times, index


def _held_increments(tc, v, omega, times) -> tuple[np.ndarray, np.ndarray]:
    """Commanded increments [ds, dtheta] over each interval of ``times`` (K,) (K - 1 each) of the commands
    ``v`` [m/s], ``omega`` [rad/s] issued at ``tc`` and held until the next (zero before the first)."""
    return HeldCommands(tc, v, omega).increments(times[:-1], times[1:])[:2]


def _with_outliers(z: np.ndarray, fraction: float, rng) -> np.ndarray:
    """``z`` with ``fraction`` of its rows replaced by readings uniform over [0, max range] x [-pi, pi)."""
    if fraction == 0 or len(z) == 0:
        return z
    z = z.copy()
    bad = rng.random(len(z)) < fraction
    k = int(np.sum(bad))
    z[bad, 0] = rng.uniform(0.0, float(np.max(z[:, 0])), k)
    z[bad, 1] = rng.uniform(-np.pi, np.pi, k)
    return z


def _initial_belief(rec, s, t_obs, ids, z, odometry, R_fix, sensor, commands) -> tuple[float, Gaussian]:
    """(start time, initial belief over the filter's state) from the first fix or the truth; the command
    calibration is estimated for velocity ``commands`` only."""
    t0, pose = first_pose(rec, s, t_obs, ids, z, odometry, R_fix)
    if not s["calibrate"] or not commands:
        return t0, calibration_prior(
            pose, sensor, len(rec.landmarks.ids), (0.0, 0.0), 0.0, (0.0, 0.0), (1.0, 0.0)
        )
    priors = (s["scale_prior_std"], s["bias_std"], s["slowdown_prior"], s["spin_scale_prior"])
    lag = (s["lag"], s["lag_std"]) if estimates_lag(s, commands) else None
    return t0, calibration_prior(pose, sensor, len(rec.landmarks.ids), *priors, lag)


def first_pose(rec: Recording, s: dict, t_obs, ids, z, odometry, R_fix) -> tuple[float, Gaussian]:
    """(start time, pose belief): the first consensus fix of the readings (``t_obs``, ``ids``, ``z``) carried
    by the command ``odometry`` that determines x and y to ``relocalize_std``, or the truth (``init``)."""
    if s["init"] == "truth" and rec.groundtruth is None:
        raise SettingsError(f"init=truth needs ground truth, and {rec.name!r} has none")
    truth = rec.groundtruth if s["init"] == "truth" else None
    lm = (rec.landmarks.ids, rec.landmarks.xy[:, :2], R_fix, s["init_window"], s["init_landmarks"])
    start = start_pose(
        t_obs,
        ids,
        z,
        *lm,
        odometry,
        truth=truth,
        t_begin=float(rec.span[0]),
        max_std=s["relocalize_std"],
        **fix_scales(s),
    )
    if start is None:
        raise SettingsError(
            f"recording {rec.name!r}: no {s['init_window']} s window with consistent readings of "
            f"{s['init_landmarks']} landmarks fixing the position to relocalize_std={s['relocalize_std']} m "
            "(use init=truth, a longer init_window or a larger relocalize_std)"
        )
    return start


def _nis_summary(nis: np.ndarray, gate: float) -> dict:
    """NIS of the readings: ``nis_mean`` over those the gate accepted (1.91 for a consistent 2-dof innovation
    gated at 0.99, 2 without a gate), ``nis_median`` over all (1.39 when consistent) and ``nis_mean_all`` over
    all (gated outliers included: a few dominate it)."""
    if len(nis) == 0:
        return {"nis_mean": None, "nis_median": None, "nis_mean_all": None}
    used = nis[nis <= (np.inf if gate >= 1 else chi2_threshold(gate, 2))]
    return {
        "nis_mean": float(np.mean(used)) if len(used) else None,
        "nis_median": float(np.median(nis)),
        "nis_mean_all": float(np.mean(nis)),
    }


def fix_scales(s: dict) -> dict:
    """What a closed-form fix allows for (``first_fix``): the prior stds of the range scale and distortion
    and of the speed and turn-rate scales (none uncalibrated)."""
    if not s["calibrate"]:
        return {}
    return {
        "range_scale_std": (s["range_scale_std"], s["range_distortion_std"]),
        "motion_scale_std": tuple(s["scale_prior_std"]),
    }


def _skipped(rec: Recording) -> int:
    return int(sum(rec.metadata.get("skipped_barcodes", {}).values()))


PIPELINE = Pipeline(
    "ekf-localization",
    "EKF against the known landmark map, commands calibrated online, NIS-gated range-bearing updates",
    settings=LOCALIZATION + ONLINE + HEALTH + FAULTS,
    run=run_localization("ekf"),
)
