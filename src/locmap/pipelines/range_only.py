"""Pipeline ``range-only``: localization from odometry and ranges to known beacons (Plaza), EKF or particles.

One pipeline, the estimator chosen by ``filter`` (``ekf`` or ``pf``). The state is the pose with the range
sensor's scale and offset (``locmap.localization.range_only``), calibrated online from no prior knowledge
beyond "close to 1 and 0". Odometry increments (or held velocity commands) drive the unicycle. Without ground
truth (``init=data``) the filter starts at the window fix: the dead-reckoned odometry path of the first
``init_window`` seconds fitted to that window's ranges, and runs from the window's first reading; the
particle filter may also start uniform over the beacons' bounding box grown by ``margin`` (``init=uniform``).
``init=truth`` starts at the true pose (evaluation only). The EKF gates readings by NIS (``gate``); the
particle filter mixes in an outlier density instead. Estimates after every update and every motion step.
"""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from ..errors import GeometryError, SettingsError
from ..estimation import ekf
from ..estimation.gaussian import Gaussian
from ..estimation.particles import ParticleSet
from ..localization.particle import MCL, MCLBelief, sample_motion, uniform_states
from ..localization.range_only import (
    CalibratedRange,
    CalibratedRangeDrive,
    initial_belief,
    range_log_likelihood,
    window_fix,
)
from ..models.motion import Unicycle
from .base import Pipeline, Result, Setting
from .kinds import NON_NEGATIVE, POSITIVE, Choice, Integer, Number, Vector
from .odometry import HELD, odometry_stream, walk

__all__ = ["PIPELINE", "SETTINGS", "run"]

SETTINGS = (
    Setting("filter", "ekf", "", "ekf or pf", Choice("ekf", "pf")),
    Setting(
        "init",
        "data",
        "",
        "data (window fix), uniform (pf only) or truth",
        Choice("data", "uniform", "truth"),
    ),
    Setting("init_window", 60.0, "s", "length of the first window fitted for the start", POSITIVE),
    Setting("range_std", 0.5, "m", "range noise standard deviation", POSITIVE),
    Setting(
        "alpha",
        [0.005, 0.0005, 0.005, 0.0001],
        "",
        "odometry noise (a1 rad, a2 rad^2/m, a3 m, a4 m^2/rad)",
        Vector(4, ge=0.0),
    ),
    Setting("scale_std", 0.1, "", "prior standard deviation of the range scale (about 1)", NON_NEGATIVE),
    Setting("offset_std", 0.5, "m", "prior standard deviation of the range offset (about 0)", NON_NEGATIVE),
    Setting("scale_walk", 1e-4, "1/sqrt(s)", "random-walk density of the range scale", NON_NEGATIVE),
    Setting("offset_walk", 1e-3, "m/sqrt(s)", "random-walk density of the range offset", NON_NEGATIVE),
    Setting(
        "gate",
        0.999,
        "",
        "EKF: chi-square probability of the NIS gate (1 disables it)",
        Number(gt=0.0, le=1.0),
    ),
    Setting("particles", 5000, "", "PF: particle count", Integer(ge=1)),
    Setting("p_outlier", 0.05, "", "PF: probability that a reading is an outlier", Number(ge=0.0, lt=1.0)),
    Setting("max_range", 100.0, "m", "PF: the span of outlier ranges", POSITIVE),
    Setting("margin", 10.0, "m", "PF init=uniform: margin around the beacons' bounding box", NON_NEGATIVE),
)


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Run the range-only filter over ``rec``; see the module docstring."""
    s = settings
    if s["init"] == "uniform" and s["filter"] != "pf":
        raise SettingsError("init=uniform is for filter=pf; the EKF starts from the window fix (init=data)")
    if rec.beacons is None or len(rec.beacons) == 0 or "beacons" not in rec:
        raise SettingsError(f"range-only needs a beacon map and a beacons stream; {rec.name!r} lacks them")
    odo = odometry_stream(rec)
    beacons = rec.beacons
    stream = rec["beacons"]
    rows = beacons.index(np.asarray(stream["id"], dtype=np.int64))
    ranges = np.asarray(stream["range"], dtype=float)
    counters = {"readings": len(ranges), "unknown_ids": int(np.sum(rows < 0)), "used": 0, "gated_out": 0}
    t0, start = _start(rec, odo, s, stream.t, rows, ranges)
    drive = CalibratedRangeDrive()
    base = Unicycle()
    R = np.array([[s["range_std"] ** 2]])
    walks = np.array([s["scale_walk"] ** 2, s["offset_walk"] ** 2])
    if s["filter"] == "pf":
        filt = _Particles(start, s, rec, rng)
    else:
        filt = _Ekf(start, s["gate"])
    ts, means, covs = [t0], [filt.mean()], [filt.cov()]
    for step in progress(walk(rec, odo, ("beacons",)), desc="range-only"):
        if step.t <= t0:
            continue
        if step.u is not None:
            u = step.u * step.dt if odo in HELD else step.u
            filt.predict(drive, u, base.input_noise(u, s["alpha"]), walks * step.dt, rng)
        else:
            j = step.index
            if rows[j] < 0:
                continue
            ok = filt.update(beacons.xy[rows[j], :2], ranges[j], R)
            counters["used" if ok else "gated_out"] += 1
        ts.append(step.t)
        means.append(filt.mean())
        covs.append(filt.cov())
    means, covs = np.asarray(means), np.asarray(covs)
    extra = {"start_time": t0, "final_scale": float(means[-1, 3]), "final_offset": float(means[-1, 4])}
    return Result(np.asarray(ts), means[:, :3], covs[:, :3, :3], counters=counters, extra_metrics=extra)


class _Ekf:
    """The EKF over the augmented state."""

    def __init__(self, belief: Gaussian, gate: float):
        self.belief = belief
        self.gate = None if gate >= 1 else gate

    def predict(self, drive, u, U, walks, rng) -> None:
        Q = np.diag([0.0, 0.0, 0.0, *walks])
        b = ekf.predict(self.belief, drive, u, U, Q)
        self.belief = Gaussian(drive.normalize(b.mean), b.cov)

    def update(self, beacon, r, R) -> bool:
        self.belief, info = ekf.update(
            self.belief, np.array([r]), CalibratedRange(tuple(beacon)), R, self.gate
        )
        return bool(info.accepted)

    def mean(self) -> np.ndarray:
        return self.belief.mean

    def cov(self) -> np.ndarray:
        return self.belief.cov


class _Particles:
    """The particle filter over the augmented state (SIR, systematic resampling at ESS < P / 2)."""

    def __init__(self, start: Gaussian | None, s: dict, rec: Recording, rng):
        xy = rec.beacons.xy[:, :2]
        lo, hi = xy.min(axis=0) - s["margin"], xy.max(axis=0) + s["margin"]
        self.mcl = MCL(extent=(lo[0], hi[0], lo[1], hi[1]))
        n = s["particles"]
        if start is None:
            extra = [
                [1.0 - 2 * s["scale_std"], 1.0 + 2 * s["scale_std"]],
                [-2 * s["offset_std"], 2 * s["offset_std"]],
            ]
            states = uniform_states(self.mcl.extent, n, rng, extra)
        else:
            states = rng.multivariate_normal(start.mean, start.cov, n)
        self.belief = MCLBelief(ParticleSet.uniform(states))
        self.sigma = s["range_std"]
        self.p_outlier = s["p_outlier"]
        self.density = 1.0 / s["max_range"]
        self.rng = rng

    def predict(self, drive, u, U, walks, rng) -> None:
        U4 = np.zeros((4, 4))
        U4[:2, :2] = U
        U4[2, 2], U4[3, 3] = walks
        p = self.belief.particles
        states = drive.normalize(sample_motion(p.states, drive, np.array([*u, 0.0, 0.0]), U4, rng))
        self.belief = MCLBelief(ParticleSet(states, p.log_weights))

    def update(self, beacon, r, R) -> bool:
        ll = range_log_likelihood(
            self.belief.particles.states, beacon[None], [r], self.sigma, self.p_outlier, self.density
        )
        self.belief, _ = self.mcl.update(self.belief, ll)
        self.belief, _ = self.mcl.resample(self.belief, self.rng)
        return True

    def mean(self) -> np.ndarray:
        return self.belief.mean()

    def cov(self) -> np.ndarray:
        return self.belief.cov()


def _start(rec, odo, s, t_read, rows, ranges) -> tuple[float, Gaussian | None]:
    """(start time, initial belief; None for a uniform particle start)."""
    if s["init"] == "truth":
        if rec.groundtruth is None:
            raise SettingsError(f"init=truth needs ground truth, and {rec.name!r} has none")
        t0 = max(float(rec.span[0]), float(rec.groundtruth.t[0]))
        pose = rec.groundtruth.interpolate(np.array([t0])).planar[0]
        P = np.diag([1e-4, 1e-4, 1e-4, s["scale_std"] ** 2, s["offset_std"] ** 2])
        return t0, Gaussian(np.array([*pose, 1.0, 0.0]), P)
    known = np.flatnonzero(rows >= 0)
    if known.size == 0:
        raise SettingsError(f"recording {rec.name!r} has no reading of a known beacon")
    t0 = float(t_read[known[0]])
    if s["init"] == "uniform":
        return t0, None
    path, idx = _window_path(rec, odo, t0, t0 + s["init_window"], rows)
    try:
        fix = window_fix(path, ranges[idx], rec.beacons.xy[rows[idx], :2], s["range_std"])
    except GeometryError as e:
        raise SettingsError(f"no window fix in the first {s['init_window']} s of {rec.name!r}: {e}") from None
    return t0, initial_belief(fix, s["scale_std"], s["offset_std"])


def _window_path(rec, odo, t0, t1, rows) -> tuple[np.ndarray, np.ndarray]:
    """The dead-reckoned poses (odometry frame, origin at ``t0``) at each known reading in [t0, t1], and the
    readings' indices."""
    unicycle = Unicycle()
    pose = np.zeros(3)
    path, idx = [], []
    for step in walk(rec, odo, ("beacons",)):
        if step.t < t0:
            continue
        if step.t > t1:
            break
        if step.u is not None:
            pose = unicycle.f(pose, step.u * step.dt if odo in HELD else step.u)
        elif rows[step.index] >= 0:
            path.append(pose)
            idx.append(step.index)
    return np.asarray(path).reshape(-1, 3), np.asarray(idx, dtype=int)


PIPELINE = Pipeline(
    "range-only",
    "Range-only localization on beacons (EKF or particle filter), range scale and offset calibrated online",
    SETTINGS,
    run,
)
