"""Pipeline ``grid-localization``: the histogram filter over (x, y, theta) cells against a landmark map.

Global localization from a uniform belief over the map's bounding box grown by ``margin`` (every heading).
Held velocity commands (delayed by the drive's dead time ``lag``) drive as the robots drive them (MR.CLAM,
``evidence/localization_errors.py``: the turn at ``turn_scale`` of the command, the speed down by
``slowdown`` |omega|); held commands or increments are summed over at most ``merge_dt`` seconds and applied
by ``locmap.localization.grid.predict_motion`` with a blur from the distance, the turn and the time
(``drift``: the heading diffusion of a turn-rate error of 0.05 rad/s correlated over 2 s, sigma sqrt(2 tau)).
Range-bearing readings of known landmarks multiply the belief by their likelihood at the cell centres. The
range is first corrected by the camera's range model r = (s + d b^2) r_true; its error is white noise plus
two errors correlated in time (each landmark's, and one common to all landmarks), first-order Gauss-Markov,
entered as the variance per reading that gives the information of the correlated sequence,
std^2 (1 + rho) / (1 - rho) with rho = exp(-dt / tau) since the previous reading (of that landmark, of any
landmark): readings 0.24 s apart of an error correlated over 10 s are worth one in 80, not each a new one.
The noise also includes the cells' own spread, so a coarse grid is not overconfident. Estimates: the
belief's mean and covariance (plus the in-cell variance res^2 / 12) after every update and every applied
motion.

The heading cell is 10 deg (36 cells), so that its own spread res / sqrt(12) = 0.05 rad, which enters every
bearing's noise, is no larger than the bearing noise itself (``bearing_std``); with 15 deg cells it was 0.076
rad, and a heading off its cell's centre by up to 7.5 deg moved the belief sideways by 0.13 m per metre
driven (each heading slice moves along its centre heading), which the readings then traded against the
position.

Defaults, from MR.CLAM Dataset7 against the Vicon truth (analysis only, the same on every robot): range
model s = 1.025-1.05 and d = -0.44..-0.53 on the five robots (taken 1.035, -0.47); after it the range error
has a std of 0.04-0.09 m (0.03-0.05 m robust), correlated at 0.6-0.7 (one landmark, 0.25-2 s), 0.45-0.65
(5 s), 0.2-0.65 (10 s), and 0.1-0.45 between consecutive readings of different landmarks: white 0.025 m,
per-landmark 0.03 m over 10 s, common 0.03 m over 3 s. Command lag, turn scales and slowdown as
``locmap.localization.calibration`` documents them (0.2 s; 0.8-0.9 driving, 0.5-0.7 in place; 0.8 s/rad).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..data.recording import Recording, Stream
from ..errors import SettingsError
from ..estimation.histogram import HistogramFilter
from ..localization.calibration import SPIN_SPEED
from ..localization.grid import cell_poses, pose_grid, predict_motion
from ..localization.particle import point_log_likelihood
from ..models.sensors import RangeBearing
from .base import Pipeline, Result, Setting
from .kinds import NON_NEGATIVE, POSITIVE, Integer, Number, Vector
from .odometry import HELD, odometry_stream, walk

SETTINGS = (
    Setting("resolution", 0.2, "m", "cell size in x and y", POSITIVE),
    Setting(
        "headings",
        36,
        "",
        "heading cells over the circle (10 deg: a cell's own spread res / sqrt(12) about the bearing noise)",
        Integer(ge=4),
    ),
    Setting("margin", 1.0, "m", "margin around the landmarks' bounding box", NON_NEGATIVE),
    Setting(
        "range_model",
        [1.035, -0.47],
        "-, 1/rad^2",
        "the camera's range is (s + d bearing^2) times the true one: [s, d] (s > 0, s + d > 0)",
        Vector(2),
    ),
    Setting(
        "range_std", 0.025, "m", "white range noise standard deviation (after the range model)", POSITIVE
    ),
    Setting(
        "range_error_std", 0.03, "m", "stationary std of each landmark's correlated range error", NON_NEGATIVE
    ),
    Setting("range_error_tau", 10.0, "s", "correlation time of a landmark's range error", POSITIVE),
    Setting(
        "range_common_std",
        0.03,
        "m",
        "stationary std of the range error common to all landmarks",
        NON_NEGATIVE,
    ),
    Setting("range_common_tau", 3.0, "s", "correlation time of the common range error", POSITIVE),
    Setting("bearing_std", 0.05, "rad", "bearing noise standard deviation", POSITIVE),
    Setting("p_outlier", 0.05, "", "probability that a reading is an outlier", Number(ge=0.0, lt=1.0)),
    Setting("max_range", 10.0, "m", "the sensor's range span for the outlier density", POSITIVE),
    Setting(
        "motion_noise",
        [0.1, 0.2],
        "",
        "position std per sqrt(m) travelled, heading std per sqrt(rad) turned",
        Vector(2, ge=0.0),
    ),
    Setting(
        "drift",
        [0.05, 0.1],
        "m/sqrt(s), rad/sqrt(s)",
        "position and heading diffusion with time (heading: turn-rate error 0.05 rad/s correlated over 2 s)",
        Vector(2, ge=0.0),
    ),
    Setting(
        "lag", 0.2, "s", "dead time between a logged (held) command and the drive acting on it", NON_NEGATIVE
    ),
    Setting(
        "turn_scale",
        [0.85, 0.6],
        "",
        "true/commanded turn rate of a held command while driving and when turning in place",
        Vector(2, ge=0.0),
    ),
    Setting(
        "slowdown",
        0.8,
        "s/rad",
        "a held command's speed is (1 - slowdown |omega|) times the commanded one",
        NON_NEGATIVE,
    ),
    Setting("merge_dt", 0.5, "s", "apply motion at least this often (and before every update)", POSITIVE),
)


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Run grid localization over ``rec``; see the module docstring."""
    if rec.landmarks is None or len(rec.landmarks) == 0 or "landmarks" not in rec:
        raise SettingsError(
            f"grid-localization needs a landmark map and a landmarks stream; {rec.name!r} lacks it"
        )
    s = settings
    scale, distortion = s["range_model"]
    if not (scale > 0 and scale + distortion > 0):
        raise SettingsError(
            f"setting range_model: got {s['range_model']}, expected [s, d] with s > 0 and s + d > 0"
        )
    odo = odometry_stream(rec)
    if odo not in ("velocity", "increments"):
        raise SettingsError(f"grid-localization reads velocity or increments odometry, not {odo!r}")
    if s["lag"] and odo in HELD:
        moved = rec[odo]
        rec = replace(rec, streams={**rec.streams, odo: Stream(moved.t + s["lag"], moved.fields)})
    lm = rec.landmarks
    xy = lm.xy[:, :2]
    lo, hi = xy.min(axis=0) - s["margin"], xy.max(axis=0) + s["margin"]
    grid = pose_grid((lo[0], hi[0], lo[1], hi[1]), s["resolution"], s["headings"])
    hf = HistogramFilter.uniform(grid)
    poses = cell_poses(grid)
    in_cell = np.diag(grid.resolution**2 / 12.0)
    sensor = RangeBearing()
    res_theta = grid.resolution[2]
    white_r = s["range_std"] ** 2 + s["resolution"] ** 2 / 6.0
    var_b = s["bearing_std"] ** 2 + res_theta**2 / 12.0
    k_move, k_spin = s["turn_scale"]
    last_seen: dict[int, float] = {}
    last_reading = None
    density = 1.0 / (s["max_range"] * 2.0 * math.pi)
    k_xy, k_th = s["motion_noise"]
    q_xy, q_th = s["drift"]
    stream = rec["landmarks"]
    counters = {"measurements": 0, "unknown_ids": 0, "updates": 0, "motion_steps": 0}
    ts, means, covs = [], [], []
    ds = dth = travel = turn = elapsed = 0.0
    t_start = None

    def record(t):
        ts.append(t)
        means.append(hf.mean())
        covs.append(hf.cov() + in_cell)

    def flush():
        nonlocal hf, ds, dth, travel, turn, elapsed, t_start
        if t_start is None:
            return
        std_xy = math.sqrt(k_xy**2 * travel + q_xy**2 * elapsed)
        std_th = math.sqrt(k_th**2 * turn + q_th**2 * elapsed)
        hf = predict_motion(hf, ds, dth, std_xy, std_th)
        counters["motion_steps"] += 1
        ds = dth = travel = turn = elapsed = 0.0
        t_start = None

    t_last = None
    for step in progress(walk(rec, odo, ("landmarks",)), desc="grid-localization"):
        if step.u is not None:
            u = _actual(step.u, step.dt, k_move, k_spin, s["slowdown"]) if odo in HELD else step.u
            if t_start is None:
                t_start = step.t - step.dt
            ds, dth = ds + u[0], dth + u[1]
            travel, turn, elapsed = travel + abs(u[0]), turn + abs(u[1]), elapsed + step.dt
            t_last = step.t
            if step.t - t_start >= s["merge_dt"]:
                flush()
                record(t_last)
            continue
        row = stream.row(step.index)
        ids = np.atleast_1d(np.asarray(row["id"], dtype=np.int64))
        z = np.column_stack([np.atleast_1d(row["range"]), np.atleast_1d(row["bearing"])]).astype(float)
        rows = lm.index(ids)
        counters["measurements"] += len(ids)
        counters["unknown_ids"] += int(np.sum(rows < 0))
        known = rows >= 0
        if not np.any(known):
            continue
        flush()
        common = _correlated(s["range_common_std"], step.t, last_reading, s["range_common_tau"])
        ll = 0.0
        for j, (r, b) in zip(rows[known].tolist(), z[known].tolist(), strict=True):
            own = _correlated(s["range_error_std"], step.t, last_seen.get(j), s["range_error_tau"])
            R = np.diag([white_r + common + own, var_b])
            zj = np.array([[r / (scale + distortion * b * b), b]])
            ll = ll + point_log_likelihood(poses, sensor, xy[j : j + 1], zj, R, s["p_outlier"], density)
            last_seen[j] = step.t
        last_reading = step.t
        hf = hf.update(np.exp(ll - ll.max()).reshape(grid.shape))
        counters["updates"] += 1
        record(step.t)
    flush()
    if t_last is not None and (not ts or t_last > ts[-1]):
        record(t_last)
    if not ts:
        raise SettingsError(f"recording {rec.name!r} has no odometry or measurements to run on")
    counters["cells"] = int(np.prod(grid.shape))
    return Result(np.asarray(ts), np.asarray(means), np.asarray(covs), counters=counters)


def _actual(command, dt: float, k_move: float, k_spin: float, slowdown: float) -> np.ndarray:
    """The increments [ds, dtheta] [m, rad] a held command [v, omega] drives in ``dt``: the speed times
    (1 - slowdown |omega|) (not below 0), the turn rate times ``k_move``, or ``k_spin`` in place."""
    v, w = float(command[0]), float(command[1])
    k = k_move if abs(v) > SPIN_SPEED else k_spin
    return np.array([max(0.0, 1.0 - slowdown * abs(w)) * v * dt, k * w * dt])


def _correlated(std: float, t: float, previous: float | None, tau: float) -> float:
    """The variance a reading at ``t`` adds for an error of stationary ``std`` correlated by
    rho = exp(-dt / tau) with the reading at ``previous``: std^2 (1 + rho) / (1 - rho), the variance per
    reading that gives a stationary state the information of the correlated sequence (a first-order
    Gauss-Markov error; the first reading: std^2). dt is at least 1 ms, the log's time resolution."""
    if previous is None or std == 0.0:
        return std * std
    rho = math.exp(-max(t - previous, 1e-3) / tau)
    return std * std * (1.0 + rho) / (1.0 - rho)


PIPELINE = Pipeline(
    "grid-localization",
    "Grid (histogram) localization over (x, y, theta) cells on a landmark map, from a uniform belief",
    SETTINGS,
    run,
)
