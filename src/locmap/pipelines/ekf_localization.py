"""ekf-localization: EKF against a known landmark map from velocity commands and range-bearing readings.

The recording needs a held ``velocity`` stream (or any odometry stream of ``walk``: increments are used as
they are) and a ``landmarks`` stream (id, range, bearing, one reading per event or ragged) with the map in
``rec.landmarks``. With ``calibrate`` the state carries the command calibration of
``locmap.localization.calibration`` (speed and turn-rate scales, a correlated turn-rate error), estimated
online; ``lag`` delays the commands by the drive's dead time. The filter starts at the first closed-form
fix from two or more landmarks (``init=data``) or at the true pose (``init=truth``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..data.recording import Recording, Stream
from ..errors import SettingsError
from ..estimation.gaussian import Gaussian
from ..localization.calibration import STATE_LABELS, CommandCalibration
from ..localization.ekf import LandmarkLocalizer, first_fix, smooth
from ..models.motion import Unicycle, velocity_increment
from .base import Pipeline, Result, Setting
from .odometry import HELD, odometry_stream, walk

SETTINGS = (
    Setting(
        "init", "data", "", "data: first fix from >= 2 landmarks; truth: the true pose (evaluation only)"
    ),
    Setting("init_window", 5.0, "s", "readings of the first fix lie within this window"),
    Setting("init_landmarks", 3, "", "distinct landmarks the first fix needs (at least 2)"),
    Setting("range_std", 0.15, "m", "range noise (standard deviation)"),
    Setting("bearing_std", 0.02, "rad", "bearing noise (standard deviation)"),
    Setting("gate", 0.99, "", "chi-square probability of the NIS validation gate (1 disables it)"),
    Setting("alpha", [0.01, 0.001, 0.001, 0.0001], "", "input noise (a1 rad, a2 rad^2/m, a3 m, a4 m^2/rad)"),
    Setting("calibrate", True, "", "estimate speed/turn-rate scales and a correlated turn-rate error online"),
    Setting("lag", 0.2, "s", "dead time between a logged command and the drive acting on it"),
    Setting("scale_prior_std", [0.1, 0.3], "", "prior standard deviation of the speed and turn-rate scales"),
    Setting(
        "scale_walk", [0.002, 0.01], "1/sqrt(s)", "random-walk density of the speed and turn-rate scales"
    ),
    Setting("bias_std", 0.05, "rad/s", "stationary std of the correlated turn-rate error"),
    Setting("bias_tau", 2.0, "s", "correlation time of the turn-rate error"),
    Setting("epoch", 0.1, "s", "longest time between estimate epochs"),
    Setting("smooth", False, "", "Rauch-Tung-Striebel smoothing of the filtered run"),
    Setting(
        "outliers", 0.0, "", "fraction of readings replaced by uniform outliers (robustness experiments)"
    ),
)


def run_localization(estimator: str):
    """The pipeline function for ``estimator`` ("ekf" or "ukf")."""

    def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
        return _run(rec, settings, rng, progress, estimator)

    return run


def _run(rec, settings, rng, progress, estimator) -> Result:
    s = _checked(settings, estimator)
    if rec.landmarks is None or "landmarks" not in rec:
        raise SettingsError(f"recording {rec.name!r} has no landmark map and landmark readings")
    odo = odometry_stream(rec)
    if s["lag"] and odo in HELD:
        moved = rec[odo]
        rec = replace(rec, streams={**rec.streams, odo: Stream(moved.t + s["lag"], moved.fields)})
    t_obs, ids, z = _flat_readings(rec["landmarks"])
    z = _with_outliers(z, s["outliers"], rng)
    R = np.diag([s["range_std"] ** 2, s["bearing_std"] ** 2])
    t0, belief = _initial_belief(rec, s, t_obs, ids, z, R)
    calibration = CommandCalibration(tuple(s["scale_walk"]), s["bias_std"], s["bias_tau"])
    filt = LandmarkLocalizer(
        belief,
        rec.landmarks.ids,
        rec.landmarks.xy[:, :2],
        R,
        gate=None if s["gate"] >= 1 else s["gate"],
        estimator=estimator,
        track_jacobians=s["smooth"],
    )
    unicycle = Unicycle()
    held = odo in HELD
    last_record, pending = t0, None
    filt.record(t0)
    flat_index = _flat_index(rec["landmarks"])
    events = walk(rec, odo, ("landmarks",))
    for step in progress(events, desc=rec.name):
        if step.t <= t0:
            continue
        if pending is not None and step.t > pending:
            filt.record(pending)
            last_record, pending = pending, None
        if step.u is None:
            for j in flat_index[step.index]:
                filt.observe(ids[j], z[j])
            pending = step.t
            continue
        span = min(step.dt, step.t - t0) if held else step.dt
        # a held command is integrated piecewise, cut where an estimate epoch falls due
        cuts, due = [], last_record + s["epoch"]
        while held and due < step.t - 1e-9:
            cuts.append(max(due, step.t - span))
            due = cuts[-1] + s["epoch"]
        previous = step.t - span
        for end in [*cuts, step.t]:
            dt = end - previous
            u = velocity_increment(step.u[0], step.u[1], dt) if held else step.u
            U = unicycle.input_noise(u, s["alpha"])
            if s["calibrate"]:
                filt.predict(calibration.step(dt), u, U, calibration.Q(dt))
            else:
                filt.predict(unicycle, u, U)
            previous = end
            if end - last_record >= s["epoch"] * (1.0 - 1e-6):
                filt.record(end)
                last_record = end
    if pending is not None:
        filt.record(pending)
    out = filt.run()
    means, covs = smooth(out) if s["smooth"] else (out.means, out.covs)
    counters = {**out.counters, "before_fix": int(np.sum(t_obs <= t0)), "skipped_barcodes": _skipped(rec)}
    extra = {"start_time": t0, "nis_mean": float(np.mean(out.nis)) if len(out.nis) else None}
    if s["calibrate"]:
        extra.update({f"final_{k}": float(out.means[-1, i]) for i, k in enumerate(STATE_LABELS) if i >= 3})
    return Result(out.t, means[:, :3], covs[:, :3, :3], counters=counters, extra_metrics=extra)


def _checked(settings: dict, estimator: str) -> dict:
    s = dict(settings)
    if s["init"] not in ("data", "truth"):
        raise SettingsError(f"init must be 'data' or 'truth', got {s['init']!r}")
    if not isinstance(s["init_landmarks"], int) or s["init_landmarks"] < 2:
        raise SettingsError(f"init_landmarks must be an integer >= 2, got {s['init_landmarks']!r}")
    for key in ("range_std", "bearing_std", "bias_tau", "epoch"):
        if not isinstance(s[key], int | float) or not s[key] > 0:
            raise SettingsError(f"{key} must be a positive number, got {s[key]!r}")
    for key in ("init_window", "lag", "bias_std"):
        if not isinstance(s[key], int | float) or s[key] < 0:
            raise SettingsError(f"{key} must be a non-negative number, got {s[key]!r}")
    if not isinstance(s["gate"], int | float) or not 0 < s["gate"] <= 1:
        raise SettingsError(f"gate must be a probability in (0, 1], got {s['gate']!r}")
    if not isinstance(s["outliers"], int | float) or not 0 <= s["outliers"] < 1:
        raise SettingsError(f"outliers must be a fraction in [0, 1), got {s['outliers']!r}")
    for key, n in (("alpha", 4), ("scale_prior_std", 2), ("scale_walk", 2)):
        v = s[key]
        if not (
            isinstance(v, list) and len(v) == n and all(isinstance(a, int | float) and a >= 0 for a in v)
        ):
            raise SettingsError(f"{key} must be a list of {n} non-negative numbers, got {v!r}")
    for key in ("calibrate", "smooth"):
        if not isinstance(s[key], bool):
            raise SettingsError(f"{key} must be true or false, got {s[key]!r}")
    if s["smooth"] and estimator != "ekf":
        raise SettingsError("smooth=true needs the EKF's Jacobians: use ekf-localization")
    return s


def _flat_readings(stream: Stream):
    """(t (K,), id (K,), z (K, 2) [range, bearing]) of every reading, one per event or ragged."""
    if stream.offsets is None:
        t = stream.t
    else:
        t = np.repeat(stream.t, np.diff(stream.offsets))
    z = np.column_stack([np.asarray(stream["range"], float), np.asarray(stream["bearing"], float)])
    return t, np.asarray(stream["id"], dtype=np.int64), z


def _flat_index(stream: Stream) -> list[range]:
    """Per event, the rows of its readings in the flat arrays."""
    if stream.offsets is None:
        return [range(i, i + 1) for i in range(len(stream))]
    o = stream.offsets
    return [range(int(o[i]), int(o[i + 1])) for i in range(len(stream))]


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


def _initial_belief(rec, s, t_obs, ids, z, R) -> tuple[float, Gaussian]:
    """(start time, initial belief over the filter's state) from the first fix or the truth."""
    if s["init"] == "truth":
        if rec.groundtruth is None:
            raise SettingsError(f"init=truth needs ground truth, and {rec.name!r} has none")
        t0 = max(float(rec.span[0]), float(rec.groundtruth.t[0]))
        pose = Gaussian(rec.groundtruth.interpolate(np.array([t0])).planar[0], np.diag([1e-4, 1e-4, 1e-4]))
    else:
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
            odometry=_dead_reckoning(rec, t_obs),
        )
        if fix is None:
            raise SettingsError(
                f"recording {rec.name!r}: no {s['init_window']} s window with readings of two landmarks "
                "for a first fix (use init=truth or a longer init_window)"
            )
        _, t0, pose = fix
    if not s["calibrate"]:
        return t0, pose
    mean = np.concatenate([pose.mean, [1.0, 1.0, 0.0]])
    cov = np.zeros((6, 6))
    cov[:3, :3] = pose.cov
    sv, sw = s["scale_prior_std"]
    cov[3:, 3:] = np.diag([sv * sv, sw * sw, s["bias_std"] ** 2])
    return t0, Gaussian(mean, cov)


def _dead_reckoning(rec: Recording, t: np.ndarray) -> np.ndarray | None:
    """Poses (K, 3) at times ``t`` dead-reckoned from the velocity commands (None without)."""
    if "velocity" not in rec:
        return None
    cmd = rec["velocity"]
    tc = np.append(cmd.t, max(float(cmd.t[-1]), float(np.max(t, initial=cmd.t[-1]))))
    dt = np.diff(tc)
    heading = np.concatenate([[0.0], np.cumsum(cmd["omega"] * dt)])
    mid = heading[:-1] + 0.5 * cmd["omega"] * dt
    x = np.concatenate([[0.0], np.cumsum(cmd["v"] * dt * np.cos(mid))])
    y = np.concatenate([[0.0], np.cumsum(cmd["v"] * dt * np.sin(mid))])
    return np.column_stack([np.interp(t, tc, x), np.interp(t, tc, y), np.interp(t, tc, heading)])


def _skipped(rec: Recording) -> int:
    return int(sum(rec.metadata.get("skipped_barcodes", {}).values()))


PIPELINE = Pipeline(
    "ekf-localization",
    "EKF against the known landmark map, commands calibrated online, NIS-gated range-bearing updates",
    settings=SETTINGS,
    run=run_localization("ekf"),
)
