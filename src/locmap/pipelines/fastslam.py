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
    n = settings["particles"]
    motion = Motion(rec, s)
    R = np.diag([s["range_std"] ** 2, s["bearing_std"] ** 2])
    pose0 = initial_pose(rec, settings["init"])
    fs = FastSlam(
        np.tile(pose0, (n, 1)),
        RangeBearing(offset=laser_offset(rec)),
        R,
        version=settings["version"],
        resample_threshold=settings["resample_threshold"],
        new_log_likelihood=settings["new_log_likelihood"],
    )
    stream = rec[kind]
    known = s["association"] == "known"
    merge = isinstance(motion.model, Unicycle)
    merge_dt = settings["merge_dt"]
    fov = math.pi if kind == "detections" else 2.0 * math.pi
    counters = dict.fromkeys(
        ("readings", "out_of_range", "unknown_ids", "associated", "new", "removed", "resamplings"), 0
    )
    ts, means, covs = [], [], []
    pending = {"u": np.zeros(2), "U": np.zeros((2, 2)), "t0": None, "t": None}

    def record(t: float) -> None:
        mean, cov = fs.estimate()
        ts.append(t)
        means.append(mean)
        covs.append(cov)

    def flush() -> None:
        if pending["t0"] is None:
            return
        fs.predict(motion.model, pending["u"], pending["U"], rng)
        record(pending["t"])
        pending.update(u=np.zeros(2), U=np.zeros((2, 2)), t0=None)

    for step in progress(walk(rec, motion.stream, (kind,)), desc="fastslam"):
        if step.u is not None:
            u, U = motion.step(step)
            if not merge:
                fs.predict(motion.model, u, U, rng)
                if not ts or step.t - ts[-1] >= 0.1:
                    record(step.t)
                continue
            if pending["t0"] is not None and step.t - pending["t0"] > merge_dt:
                flush()
            if pending["t0"] is None:
                pending["t0"] = step.t - step.dt
            pending["u"] = pending["u"] + u
            pending["U"] = pending["U"] + U
            pending["t"] = step.t
            continue
        flush()
        labels, Z, inside = ranged_readings(stream, step.index, s, counters)
        if known:
            new = fs.observe_known(labels[inside], Z[inside], rng)
            unknown = int(np.count_nonzero(inside & (labels < 0)))
            counters["unknown_ids"] += unknown
            counters["new"] += new
            counters["associated"] += int(np.count_nonzero(inside)) - unknown - new
        else:
            matched, started, removed = fs.observe_unknown(Z[inside], rng, **association(s, fov))
            counters["associated"] += matched / n
            counters["new"] += started / n
            counters["removed"] += removed / n
        counters["resamplings"] += int(fs.resample(rng))
        record(step.t)
    flush()
    if not ts:
        raise SettingsError(f"recording {rec.name!r} has no odometry or readings to run on")
    slots, xy, lcov = fs.best_map(0 if known else s["confirm"])
    if known:
        label_of = {slot: label for label, slot in fs.labels.items()}
        ids = np.array([label_of[int(k)] for k in slots], dtype=np.int64)
    else:
        ids = np.full(len(slots), -1, dtype=np.int64)
    counters["landmarks"] = len(slots)
    counters["pool_entries"] = fs.pool.size
    counters = {
        k: (round(v, 2) if isinstance(v, float) and not math.isnan(v) else v) for k, v in counters.items()
    }
    return slam_result(rec, (ts, means, covs), (ids, xy, lcov), counters, s, settings)


PIPELINE = Pipeline(
    "fastslam",
    "FastSLAM 1.0/2.0: particles of paths with per-particle landmark EKFs shared copy-on-write",
    settings=SETTINGS,
    run=run,
)
