"""Pipeline ``pf-localization``: Monte Carlo localization against the known landmark map.

Odometry (held velocity commands or increments) drives the unicycle with per-particle input noise (``alpha``)
and, with ``calibrate``, the EKF's command calibration as per-particle states (``CalibratedUnicycle``: speed
and turn-rate scales, the speed lost while turning, the turn scale in place, from uniform priors, walking
while they act, and a correlated turn-rate error); held commands are delayed by the dead time ``lag``. With
``calibrate_range`` the range-bearing calibration of ``locmap.localization.calibration.SensorCalibration``
(range scale, distortion across the field of view and offset, bearing bias, a Gauss-Markov range error common
to all landmarks and one per landmark) is Rao-Blackwellized: every particle holds its mean, the particles
share its covariance, and a reading weighs a particle by its marginal likelihood (``calibrated_update``), so
readings whose errors persist are not counted as independent. Readings that are likely outliers (mixture
probability ``p_outlier``) are counted as such. Motion steps are merged over at most ``merge_dt`` seconds.
At each resampling the poses are jittered by the regularized particle filter's kernel (``regularize``).
Noise settings shared with ``ekf-localization`` take its declarations (``defaults.LOCALIZATION``: the same
defaults, one place).

Start: at the first closed-form fix of ``init_landmarks`` landmarks within ``init_window`` s, as
``ekf-localization`` starts (``init=fix``; the readings before it are in the fix), from the uniform prior
conditioned on the first known reading (``init=reading``), from the uniform prior over the map's extent
(``init=uniform``: global localization, ``converged_after_s`` the time until the estimate stays within 0.5 m),
or at the truth (``init=truth``, evaluation only). Estimates (weighted mean and covariance, the heading on
the circle) after every measurement update and every merged motion step.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.special import logsumexp

from ..data.recording import Recording
from ..errors import SettingsError
from ..estimation.gaussian import Gaussian
from ..estimation.particles import ParticleSet
from ..geometry.angles import wrap
from ..localization.calibration import SENSOR_LABELS, STATE_LABELS
from ..localization.ekf import command_odometry, fix_noise, start_pose
from ..localization.particle import (
    MCL,
    CalibratedUnicycle,
    MCLBelief,
    calibrated_update,
    point_log_likelihood,
    propagate_calibration,
    reading_states,
)
from ..models.motion import Unicycle
from ..models.sensors import RangeBearing
from .base import Pipeline, Result, Setting
from .defaults import LOCALIZATION, SENSOR_CALIBRATION, named, sensor_calibration
from .kinds import FLAG, NON_NEGATIVE, POSITIVE, Choice, Integer, Number, Vector
from .monitoring import FAULTS, HEALTH, Watch, displaced, inject_faults, total_noise
from .odometry import HELD, delayed, planar_odometry, require_landmarks, walk
from .readings import event_readings, flat_readings

__all__ = ["DIFFUSE_DT", "PIPELINE", "SETTINGS", "run"]

_BOUNDS = Vector(2)  # [low, high] of a uniform prior; low <= high is checked with the others in ``run``
SETTINGS = (
    Setting("particles", 1000, "", "initial particle count (and the KLD maximum)", Integer(ge=1)),
    Setting(
        "init",
        "fix",
        "",
        "fix (the first closed-form fix, as ekf-localization), reading (uniform prior conditioned on the "
        "first reading), uniform (over the map's extent) or truth",
        Choice("fix", "reading", "uniform", "truth"),
    ),
    *named(LOCALIZATION, "init_window", "init_landmarks", "alpha"),
    *named(LOCALIZATION, "relocalize_after", "relocalize_window", "relocalize_std"),
    Setting(
        "calibrate",
        True,
        "",
        "speed/turn-rate scales, speed lost while turning, turn scale in place, a correlated turn-rate error",
        FLAG,
    ),
    *named(LOCALIZATION, "lag"),
    Setting("speed_scale", [0.9, 1.1], "", "speed scale k_v: uniform prior bounds", _BOUNDS),
    Setting("turn_scale", [0.5, 1.5], "", "turn-rate scale k_w while moving: uniform prior bounds", _BOUNDS),
    Setting(
        "slowdown",
        [0.0, 1.0],
        "s/rad",
        "c_v, the speed is (k_v - c_v |omega|) v: uniform prior bounds",
        _BOUNDS,
    ),
    Setting("spin_scale", [0.5, 1.5], "", "turn-rate scale k_s in place: uniform prior bounds", _BOUNDS),
    *named(LOCALIZATION, "scale_walk", "bias_std", "bias_tau"),
    Setting(
        "pose_walk",
        [0.0, 0.0],
        "m/sqrt(s), rad/sqrt(s)",
        "extra pose diffusion while moving (position, heading)",
        Vector(2, ge=0.0),
    ),
    Setting(
        "calibrate_range",
        True,
        "",
        "range scale, distortion, offset, bearing bias, correlated range errors: marginalized per particle",
        FLAG,
    ),
    *named(LOCALIZATION, "range_std", "bearing_std", *SENSOR_CALIBRATION),
    Setting(
        "p_outlier",
        0.05,
        "",
        "probability that a reading is an outlier (uniform over the sensor's span)",
        Number(ge=0.0, lt=1.0),
    ),
    Setting("max_range", 10.0, "m", "the sensor's range span for the outlier density", POSITIVE),
    Setting(
        "margin", 1.0, "m", "margin around the landmarks' bounding box for the uniform prior", NON_NEGATIVE
    ),
    Setting(
        "resample_threshold", 0.5, "", "resample when ESS < threshold * particles", Number(ge=0.0, le=1.0)
    ),
    Setting(
        "regularize", True, "", "kernel jitter of the regularized particle filter at each resampling", FLAG
    ),
    Setting("kld", False, "", "KLD-adaptive particle count at resampling", FLAG),
    Setting("n_min", 300, "", "KLD minimum particle count", Integer(ge=1)),
    Setting(
        "alpha_fast",
        0.02,
        "",
        "kidnapping recovery: fast likelihood average rate (0: no injection); its memory of 50 readings "
        "outlasts a streak of readings of one misplaced landmark (MR.CLAM Dataset1), which must not inject",
        Number(ge=0.0, le=1.0),
    ),
    Setting(
        "alpha_slow", 0.002, "", "kidnapping recovery: slow likelihood average rate", Number(ge=0.0, le=1.0)
    ),
    Setting(
        "inject_ratio", 0.2, "", "inject only while w_fast < inject_ratio * w_slow", Number(gt=0.0, le=1.0)
    ),
    Setting("merge_dt", 0.1, "s", "merge motion steps over at most this much data time", NON_NEGATIVE),
    *HEALTH,
    *FAULTS,
)


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Run MCL over ``rec``; see the module docstring."""
    require_landmarks(rec, "pf-localization")
    odo = planar_odometry(rec, "pf-localization")
    rec, faults = inject_faults(rec, settings, rng)
    watch = Watch.of(rec, settings, faults, total_noise(settings), flat_readings(rec["landmarks"]))
    rec = delayed(rec, odo, settings["lag"])
    mcl = _mcl(rec, settings)
    extra = _bounds(settings)
    sensor = sensor_calibration(settings) if settings["calibrate_range"] else None
    sensor_cov = None
    if sensor is not None:
        mean0, var0 = sensor.prior(len(rec.landmarks))
        extra = np.vstack([extra, np.column_stack([mean0, mean0])])
        sensor_cov = np.diag(var0)
    R = np.diag([settings["range_std"], settings["bearing_std"]]) ** 2
    R_first = R if sensor is None else R + np.diag([var0[4] + (sensor.range_error_std) ** 2, var0[3]])
    t0, belief = _initial(rec, mcl, settings["particles"], settings, extra, fix_noise(*np.diag(R_first)), rng)
    f = _Filter(rec, settings, odo, mcl, sensor, sensor_cov, R, R_first, extra, belief, rng)
    f.watch = watch
    if belief is not None:
        f.record(t0, belief)
    for step in progress(walk(rec, odo, ("landmarks",)), desc="pf-localization"):
        if step.t <= t0:  # before the start: the readings of a first fix are in it
            continue
        f.kidnap(step.t)
        if step.u is not None:
            f.move(step)
        else:
            f.measure(step)
    f.flush()
    if not f.ts:
        raise SettingsError(f"recording {rec.name!r} has no odometry or measurements to run on")
    return f.result(settings["calibrate"])


DIFFUSE_DT = 1.0  # s: the scales' walks and the pose diffusion act at least this often
_FIRST = len(STATE_LABELS)  # the sensor calibration's means follow the pose and command calibration
_COUNTERS = (
    "measurements",
    "used",
    "outliers",
    "unknown_ids",
    "updates",
    "resamplings",
    "degenerate",
    "injecting",
    "motion_steps",
)


def _mcl(rec: Recording, settings: dict) -> MCL:
    """The particle filter of the settings."""
    n = settings["particles"]
    return MCL(
        extent=_extent(rec, settings["margin"]),
        resample_threshold=settings["resample_threshold"],
        kld=settings["kld"],
        n_min=min(settings["n_min"], n),
        n_max=n,
        alpha_slow=settings["alpha_slow"],
        alpha_fast=settings["alpha_fast"],
        inject_ratio=settings["inject_ratio"],
        regularize=settings["regularize"],
    )


def _bounds(settings: dict) -> np.ndarray:
    """[low, high] (5, 2) of the command calibration's uniform priors (the bias starts at 0)."""
    names = ("speed_scale", "turn_scale", "bias", "slowdown", "spin_scale")
    calibrate = settings["calibrate"]
    bounds = [settings[k] for k in names if k != "bias"] if calibrate else [[1, 1], [1, 1], [0, 0], [1, 1]]
    bounds.insert(2, [0.0, 0.0])
    extra = np.array(bounds, dtype=float)
    if not np.all(extra[:, 0] <= extra[:, 1]):
        raise SettingsError(
            "speed_scale, turn_scale, slowdown, spin_scale must be [low, high] with low <= high, got "
            + ", ".join(f"{k}={settings[k]}" for k in names if k != "bias")
        )
    return extra


class _Filter:
    """The loop's state: the belief, the merged motion steps, the sensor calibration and the estimates."""

    def __init__(self, rec, settings, odo, mcl, sensor, sensor_cov, R, R_first, extra, belief, rng):
        calibrate = settings["calibrate"]
        self.rec, self.odo, self.mcl, self.rng, self.belief = rec, odo, mcl, rng, belief
        self.n, self.extra, self.R, self.R_first = settings["particles"], extra, R, R_first
        self.sensor, self.sensor_cov, self.t_sensor = sensor, sensor_cov, None
        self.bias_std = settings["bias_std"] if calibrate else 0.0
        self.walk_std = tuple(settings["scale_walk"]) if calibrate else (0.0, 0.0)
        self.pose_walk = tuple(settings["pose_walk"])
        self.model, self.base = CalibratedUnicycle(bias_tau=settings["bias_tau"]), Unicycle()
        self.alpha, self.merge_dt = settings["alpha"], settings["merge_dt"]
        self.p_out = settings["p_outlier"]
        self.density = 1.0 / (settings["max_range"] * 2.0 * math.pi)
        self.ts, self.means, self.covs, self.sizes = [], [], [], []
        self.counters = dict.fromkeys(_COUNTERS, 0)
        self.u_sum, self.U_sum, self.t_start, self.t_last = np.zeros(2), np.zeros((2, 2)), None, None
        self.walked = np.zeros(2)  # time [s] moving and turning in place since the slow noises last acted
        self.watch, self.alarm = None, False

    def record(self, t: float, b: MCLBelief) -> None:
        mean, cov = b.pose()
        self.ts.append(t)
        self.means.append(mean)
        self.covs.append(cov)
        self.sizes.append(b.particles.size)

    def move(self, step) -> None:
        """Merge an odometry step; flush the merged steps when they span more than ``merge_dt``."""
        u = step.u * step.dt if self.odo in HELD else step.u
        if self.t_start is not None and step.t - self.t_start > self.merge_dt:
            self.flush()
        if self.t_start is None:
            self.t_start = step.t - step.dt
        self.u_sum += u
        self.U_sum += self.base.input_noise(u, self.alpha)
        self.t_last = step.t

    def flush(self, measuring: bool = False) -> None:
        """Move by the merged steps; the slow noises act before a measurement and at least every
        ``DIFFUSE_DT``."""
        b = self.belief
        if b is not None and self.t_start is not None:
            dt = self.t_last - self.t_start
            motion = self.model.step(self.u_sum, dt)
            noise = motion.noise(self.U_sum, self.bias_std)
            b = self.mcl.predict(b, motion, np.array([*self.u_sum, 0.0]), noise, self.rng)
            self.walked += np.array([dt * motion.moving, dt * (motion.active and not motion.moving)])
            self.counters["motion_steps"] += 1
        walked = self.walked
        if b is not None and walked.sum() > 0 and (measuring or walked.sum() >= DIFFUSE_DT):
            states = self.model.diffuse(b.particles.states, *walked, self.walk_std, self.pose_walk, self.rng)
            b = replace(b, particles=ParticleSet(states, b.particles.log_weights))
            self.walked = np.zeros(2)
        if b is not None and self.t_start is not None:
            self.record(self.t_last, b)
        self.u_sum, self.U_sum, self.t_start = np.zeros(2), np.zeros((2, 2)), None
        self.belief = b

    def measure(self, step) -> None:
        """Weigh the particles by the known landmarks' readings of event ``step.index``, then resample."""
        ids, z = event_readings(self.rec["landmarks"], step.index)
        lm = self.rec.landmarks
        rows = lm.index(ids)
        self.counters["measurements"] += len(ids)
        self.counters["unknown_ids"] += int(np.sum(rows < 0))
        known = rows >= 0
        if not np.any(known):
            return
        self.flush(measuring=True)
        if self.belief is None:  # init=reading: the particles come from the first known reading
            first = np.flatnonzero(known)[0]
            states = reading_states(
                lm.xy[rows[first], :2], z[first], self.R_first, self.n, self.rng, self.extra
            )
            self.belief = MCLBelief(ParticleSet.uniform(states))
            self.record(step.t, self.belief)
            self.t_sensor = step.t
            return
        self._watch(step.t, rows, z, known)
        if self.sensor is None:
            states = self.belief.particles.states
            xy = lm.xy[rows[known], :2]
            ll = point_log_likelihood(states, RangeBearing(), xy, z[known], self.R, self.p_out, self.density)
            self.counters["used"] += int(np.sum(known))
        else:
            ll = self._calibrated(step.t, rows, z, known)
        mcl, counters = self.mcl, self.counters
        belief, stats = mcl.update(self.belief, ll, int(np.sum(known)))
        counters["degenerate"] += int(stats.ess < 0.01 * belief.particles.size)
        counters["updates"] += 1
        self.record(step.t, belief)  # the weighted posterior: resampling adds only sampling noise
        belief, did = mcl.resample(belief, self.rng, self.extra)
        counters["resamplings"] += int(did)
        counters["injecting"] += int(did and mcl.injection(belief) > 0.0)
        self.belief = belief
        fix = self.watch.relocalize(step.t, belief=Gaussian(*self.belief.pose())) if self.alarm else None
        if fix is not None:  # the consensus fix: the poses drawn from it, the calibration states kept
            states = self.belief.particles.states.copy()
            L = np.linalg.cholesky(fix.cov + 1e-12 * np.eye(3))
            states[:, :3] = fix.mean + self.rng.standard_normal((len(states), 3)) @ L.T
            states[:, 2] = wrap(states[:, 2])
            self.belief = replace(self.belief, particles=ParticleSet.uniform(states))
            self.record(step.t, self.belief)

    def _watch(self, t: float, rows, z, known) -> None:
        """The monitor's test of the event's readings against the pose belief before the update."""
        mean, cov = self.belief.pose()
        xy = self.rec.landmarks.xy[:, :2]
        for j in np.flatnonzero(known):
            self.alarm = self.watch.reading(t, self.watch.nis(mean, cov, xy[rows[j]], z[j]))

    def kidnap(self, t: float) -> None:
        """Displace every particle's pose by the kidnapping when it is due (``Watch.kidnap_due``)."""
        shift = self.watch.kidnap_due(t)
        if shift is not None and self.belief is not None:
            states = self.belief.particles.states.copy()
            states[:, :3] = displaced(states[:, :3], shift)
            self.belief = replace(
                self.belief, particles=ParticleSet(states, self.belief.particles.log_weights)
            )

    def _calibrated(self, t: float, rows, z, known) -> np.ndarray:
        """The readings' log-likelihoods with the sensor calibration marginalized (``calibrated_update``)."""
        p, sensor, lm = self.belief.particles, self.sensor, self.rec.landmarks
        dt = t - (t if self.t_sensor is None else self.t_sensor)
        states, cov = propagate_calibration(p.states, _FIRST, self.sensor_cov, sensor, dt)
        self.t_sensor = t
        lw, ll = p.log_weights, np.zeros(p.size)
        for j in np.flatnonzero(known):
            xy = lm.xy[rows[j], :2]
            out = calibrated_update(
                states, _FIRST, cov, xy, rows[j], z[j], self.R, lw + ll, self.p_out, self.density
            )
            states, cov, ll = out.states, out.cov, ll + out.log_likelihood
            inlier = float(np.exp(lw + ll - logsumexp(lw + ll)) @ out.inlier) >= 0.5
            self.counters["used" if inlier else "outliers"] += 1
        self.sensor_cov = cov
        self.belief = replace(self.belief, particles=ParticleSet(states, p.log_weights))
        return ll

    def result(self, calibrate: bool) -> Result:
        """The estimates, the counters and the particle counts and final calibration as metrics."""
        sizes, counters = np.asarray(self.sizes), self.counters
        counters["particles_min"] = int(sizes.min())
        counters["particles_max"] = int(sizes.max())
        extra_metrics = {"particles_mean": float(sizes.mean()), **self.watch.metrics(self.ts[-1])}
        final = self.belief.particles.weights @ self.belief.particles.states
        if calibrate:
            labels = STATE_LABELS[3:] + (SENSOR_LABELS[:4] if self.sensor is not None else ())
            extra_metrics.update({f"final_{k}": float(final[3 + i]) for i, k in enumerate(labels)})
        elif self.sensor is not None:
            extra_metrics.update(
                {f"final_{k}": float(final[_FIRST + i]) for i, k in enumerate(SENSOR_LABELS[:4])}
            )
        return Result(
            np.asarray(self.ts),
            np.asarray(self.means),
            np.asarray(self.covs),
            counters=counters,
            extra_metrics=extra_metrics,
            scoring=self.watch.scoring(self.ts[-1]),
        )


def _initial(rec: Recording, mcl: MCL, n: int, settings, extra, R_fix, rng) -> tuple[float, MCLBelief | None]:
    """(start time, initial belief); the belief is None for ``reading`` (drawn at the first known reading)."""
    init, t_begin = settings["init"], float(rec.span[0]) - 1.0
    if init == "reading":
        return t_begin, None
    if init == "uniform":
        return t_begin, mcl.uniform(n, rng, extra)
    if init == "truth" and rec.groundtruth is None:
        raise SettingsError("init=truth needs ground truth in the recording")
    if init == "fix" and "velocity" not in rec:
        raise SettingsError(f"init=fix needs velocity commands, and {rec.name!r} has none: use init=reading")
    t0, pose = _start(rec, settings, R_fix)
    L = np.linalg.cholesky(pose.cov + 1e-12 * np.eye(3))
    states = pose.mean + rng.standard_normal((n, 3)) @ L.T
    states[:, 2] = wrap(states[:, 2])
    states = np.column_stack([states, rng.uniform(extra[:, 0], extra[:, 1], (n, len(extra)))])
    return t0, MCLBelief(ParticleSet.uniform(states))


def _start(rec: Recording, settings, R_fix) -> tuple[float, Gaussian]:
    """The first closed-form fix of ``ekf-localization`` (its start), or the truth's first pose."""
    if settings["init"] == "truth":
        t0 = float(max(rec.span[0], rec.groundtruth.t[0]))
        pose = rec.groundtruth.interpolate(np.array([t0])).planar[0]
        return t0, Gaussian(pose, np.diag([0.05, 0.05, 0.02]) ** 2)
    window, count = settings["init_window"], settings["init_landmarks"]
    t, ids, z = flat_readings(rec["landmarks"])
    cmd = rec["velocity"]
    dr = command_odometry(cmd.t, cmd["v"], cmd["omega"], t)
    lm = rec.landmarks
    start = start_pose(t, ids, z, lm.ids, lm.xy[:, :2], R_fix, window, count, dr)
    if start is None:
        raise SettingsError(
            f"recording {rec.name!r}: no {window} s window with readings of {count} landmarks for a first "
            "fix (use init=reading or init=uniform)"
        )
    return start


def _extent(rec: Recording, margin: float) -> tuple[float, float, float, float]:
    """The simulator's world extent when recorded, else the landmarks' bounding box grown by ``margin``."""
    world = rec.metadata.get("world")
    if isinstance(world, dict) and "extent" in world:
        return tuple(float(v) for v in world["extent"])
    xy = rec.landmarks.xy[:, :2]
    lo, hi = xy.min(axis=0) - margin, xy.max(axis=0) + margin
    return (lo[0], hi[0], lo[1], hi[1])


PIPELINE = Pipeline(
    "pf-localization",
    "Monte Carlo localization (particle filter, KLD-adaptive, kidnapping recovery) on a landmark map",
    SETTINGS,
    run,
)
