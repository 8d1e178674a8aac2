"""Pipeline ``grid-localization``: the histogram filter over (x, y, theta) cells against a landmark map.

Global localization from a uniform belief over the map's bounding box grown by ``margin`` (every heading).
Held velocity commands (delayed by the drive's dead time ``lag``) or increments are summed over at most
``merge_dt`` seconds and applied by ``locmap.localization.grid.predict_motion``; range-bearing readings of
known landmarks multiply the belief by their likelihood at the cell centres (the noise includes the cells'
own spread, so a coarse grid is not overconfident). Estimates: the belief's mean and covariance (plus the
in-cell variance res^2 / 12) after every update and every applied motion.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..data.recording import Recording, Stream
from ..errors import SettingsError
from ..estimation.histogram import HistogramFilter
from ..localization.grid import cell_poses, pose_grid, predict_motion
from ..localization.particle import point_log_likelihood
from ..models.sensors import RangeBearing
from .base import Pipeline, Result, Setting
from .odometry import HELD, odometry_stream, walk

SETTINGS = (
    Setting("resolution", 0.2, "m", "cell size in x and y"),
    Setting("headings", 24, "", "heading cells over the circle"),
    Setting("margin", 1.0, "m", "margin around the landmarks' bounding box"),
    Setting("range_std", 0.2, "m", "range noise standard deviation"),
    Setting("bearing_std", 0.05, "rad", "bearing noise standard deviation"),
    Setting("p_outlier", 0.05, "", "probability that a reading is an outlier"),
    Setting("max_range", 10.0, "m", "the sensor's range span for the outlier density"),
    Setting(
        "motion_noise", [0.1, 0.2], "", "position std per sqrt(m) travelled, heading std per sqrt(rad) turned"
    ),
    Setting("drift", [0.05, 0.05], "m/sqrt(s), rad/sqrt(s)", "position and heading diffusion with time"),
    Setting("lag", 0.2, "s", "dead time between a logged (held) command and the drive acting on it"),
    Setting("merge_dt", 0.5, "s", "apply motion at least this often (and before every update)"),
)


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Run grid localization over ``rec``; see the module docstring."""
    if rec.landmarks is None or len(rec.landmarks) == 0 or "landmarks" not in rec:
        raise SettingsError(
            f"grid-localization needs a landmark map and a landmarks stream; {rec.name!r} lacks it"
        )
    s = _checked(settings)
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
    R = np.diag(
        [s["range_std"] ** 2 + s["resolution"] ** 2 / 6.0, s["bearing_std"] ** 2 + res_theta**2 / 12.0]
    )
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
            u = step.u * step.dt if odo in HELD else step.u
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
        ll = point_log_likelihood(poses, sensor, xy[rows[known]], z[known], R, s["p_outlier"], density)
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


def _checked(settings: dict) -> dict:
    s = dict(settings)
    for key in ("resolution", "range_std", "bearing_std", "max_range", "merge_dt"):
        if not _number(s[key]) or not s[key] > 0:
            raise SettingsError(f"{key} must be a positive number, got {s[key]!r}")
    for key in ("margin", "lag"):
        if not _number(s[key]) or s[key] < 0:
            raise SettingsError(f"{key} must be a non-negative number, got {s[key]!r}")
    if not isinstance(s["headings"], int) or isinstance(s["headings"], bool) or s["headings"] < 4:
        raise SettingsError(f"headings must be an integer >= 4, got {s['headings']!r}")
    if not _number(s["p_outlier"]) or not 0 <= s["p_outlier"] < 1:
        raise SettingsError(f"p_outlier must lie in [0, 1), got {s['p_outlier']!r}")
    for key in ("motion_noise", "drift"):
        v = s[key]
        if not (isinstance(v, list) and len(v) == 2 and all(_number(a) and a >= 0 for a in v)):
            raise SettingsError(f"{key} must be a list of 2 non-negative numbers, got {v!r}")
    return s


def _number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


PIPELINE = Pipeline(
    "grid-localization",
    "Grid (histogram) localization over (x, y, theta) cells on a landmark map, from a uniform belief",
    SETTINGS,
    run,
)
