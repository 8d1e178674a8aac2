"""Pipeline ``fastslam``: FastSLAM 1.0 or 2.0 (``locmap.slam.fastslam``) over odometry and point readings.

The glue is the ``ekf-slam`` pipeline's (``locmap.pipelines.ekf_slam``: streams, motion models, per-dataset
profiles, aligned scores, ``landmarks.csv``), with the particle filter's own settings. Unicycle motion
steps are merged over at most ``merge_dt`` seconds of data (their increments and covariances add), so the
cost does not grow with the odometry rate. The map written is the heaviest particle's at the end; estimates
are the weighted particle mean and covariance after every scan and merged motion step. With unknown
association each particle prunes its spurious landmarks (``confirm``, ``max_misses``, ``patience``, within
``max_range`` and the detections' 180 degree field of view); counters ``new`` and ``removed`` are per particle
on average, and the map written holds the heaviest particle's confirmed landmarks.
"""

from __future__ import annotations

import math

import numpy as np

from ..data.recording import Recording
from ..errors import SettingsError
from ..models.motion import Unicycle
from ..models.sensors import RangeBearing
from ..slam.fastslam import FastSlam
from .base import Pipeline, Result, Setting
from .defaults import SLAM, without
from .ekf_slam import Motion, association, initial_pose, laser_offset, profile, ranged_readings, slam_result
from .kinds import NON_NEGATIVE, Choice, Integer, Number
from .odometry import walk

__all__ = ["PIPELINE", "SETTINGS", "run"]

SETTINGS = (
    Setting(
        "version",
        2,
        "",
        "FastSLAM 1 (motion proposal) or 2 (proposal conditioned on the readings)",
        Choice(1, 2),
    ),
    Setting("particles", 100, "", "number of particles", Integer(ge=1)),
    Setting(
        "resample_threshold", 0.5, "", "resample when ESS < threshold * particles", Number(gt=0.0, le=1.0)
    ),
    Setting("new_log_likelihood", -8.0, "", "log weight of a reading that starts a landmark", Number()),
    Setting(
        "merge_dt", 0.1, "s", "merge unicycle motion steps over at most this much data time", NON_NEGATIVE
    ),
    *without(SLAM, "method"),
)


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Run FastSLAM over ``rec``; see the module docstring."""
    kind, s = profile(rec, settings)
    f = _Run(rec, kind, s, settings, rng)
    for step in progress(walk(rec, f.motion.stream, (kind,)), desc="fastslam"):
        if step.u is not None:
            f.move(step)
        else:
            f.flush()
            f.observe(step)
    f.flush()
    if not f.ts:
        raise SettingsError(f"recording {rec.name!r} has no odometry or readings to run on")
    return f.result(rec, settings)


class _Run:
    """The loop's state: the filter, the merged unicycle steps, the counters and the estimates."""

    def __init__(self, rec: Recording, kind: str, s: dict, settings: dict, rng: np.random.Generator):
        self.n, self.s, self.rng = settings["particles"], s, rng
        self.motion = Motion(rec, s)
        R = np.diag([s["range_std"] ** 2, s["bearing_std"] ** 2])
        pose0 = initial_pose(rec, settings["init"])
        self.fs = FastSlam(
            np.tile(pose0, (self.n, 1)),
            RangeBearing(offset=laser_offset(rec)),
            R,
            version=settings["version"],
            resample_threshold=settings["resample_threshold"],
            new_log_likelihood=settings["new_log_likelihood"],
        )
        self.stream = rec[kind]
        self.known = s["association"] == "known"
        self.merge = isinstance(self.motion.model, Unicycle)
        self.merge_dt = settings["merge_dt"]
        self.fov = math.pi if kind == "detections" else 2.0 * math.pi
        self.counters = dict.fromkeys(
            ("readings", "out_of_range", "unknown_ids", "associated", "new", "removed", "resamplings"), 0
        )
        self.ts, self.means, self.covs = [], [], []
        self.u, self.U, self.t0, self.t = np.zeros(2), np.zeros((2, 2)), None, None

    def record(self, t: float) -> None:
        mean, cov = self.fs.estimate()
        self.ts.append(t)
        self.means.append(mean)
        self.covs.append(cov)

    def flush(self) -> None:
        """Move the particles by the merged steps."""
        if self.t0 is None:
            return
        self.fs.predict(self.motion.model, self.u, self.U, self.rng)
        self.record(self.t)
        self.u, self.U, self.t0 = np.zeros(2), np.zeros((2, 2)), None

    def move(self, step) -> None:
        """Apply an odometry step, merged over at most ``merge_dt`` for the unicycle."""
        u, U = self.motion.step(step)
        if not self.merge:
            self.fs.predict(self.motion.model, u, U, self.rng)
            if not self.ts or step.t - self.ts[-1] >= 0.1:
                self.record(step.t)
            return
        if self.t0 is not None and step.t - self.t0 > self.merge_dt:
            self.flush()
        if self.t0 is None:
            self.t0 = step.t - step.dt
        self.u = self.u + u
        self.U = self.U + U
        self.t = step.t

    def observe(self, step) -> None:
        """Update by the readings of event ``step.index`` (known or unknown association), then resample."""
        fs, counters, s, rng = self.fs, self.counters, self.s, self.rng
        labels, Z, inside = ranged_readings(self.stream, step.index, s, counters)
        if self.known:
            new = fs.observe_known(labels[inside], Z[inside], rng)
            unknown = int(np.count_nonzero(inside & (labels < 0)))
            counters["unknown_ids"] += unknown
            counters["new"] += new
            counters["associated"] += int(np.count_nonzero(inside)) - unknown - new
        else:
            matched, started, removed = fs.observe_unknown(Z[inside], rng, **association(s, self.fov))
            counters["associated"] += matched / self.n
            counters["new"] += started / self.n
            counters["removed"] += removed / self.n
        counters["resamplings"] += int(fs.resample(rng))
        self.record(step.t)

    def result(self, rec: Recording, settings: dict) -> Result:
        """The estimates and the best particle's map (confirmed landmarks for unknown association)."""
        fs, counters = self.fs, self.counters
        slots, xy, lcov = fs.best_map(0 if self.known else self.s["confirm"])
        if self.known:
            label_of = {slot: label for label, slot in fs.labels.items()}
            ids = np.array([label_of[int(k)] for k in slots], dtype=np.int64)
        else:
            ids = np.full(len(slots), -1, dtype=np.int64)
        counters["landmarks"] = len(slots)
        counters["pool_entries"] = fs.pool.size
        counters = {
            k: (round(v, 2) if isinstance(v, float) and not math.isnan(v) else v) for k, v in counters.items()
        }
        return slam_result(rec, (self.ts, self.means, self.covs), (ids, xy, lcov), counters, self.s, settings)


PIPELINE = Pipeline(
    "fastslam",
    "FastSLAM 1.0/2.0: particles of paths with per-particle landmark EKFs shared copy-on-write",
    settings=SETTINGS,
    run=run,
)
