"""Pipeline ``pf-localization``: Monte Carlo localization against the known landmark map.

Odometry (held velocity commands or increments) drives the unicycle motion model with per-particle input
noise and, with ``calibrate``, the command calibration as per-particle states (``CalibratedUnicycle``: speed
and turn-rate scales drawn from uniform priors ``speed_scale``, ``turn_scale`` and walking, and a correlated
turn-rate error), estimated online; held commands are delayed by the drive's dead time ``lag``. Range-bearing
readings of known landmarks reweight the particles (unknown ids are skipped and counted). Motion steps are
merged over at most ``merge_dt`` seconds of data (their increments and input covariances add), so the cost
does not grow with the odometry rate.

Global localization: from the uniform prior conditioned on the first known reading (``init=reading``: the
poses consistent with it), from the uniform prior over the map's extent (``init=uniform``), or at the truth
(``init=truth``, evaluation only). Estimates (weighted mean and covariance, the heading on the circle) after
every measurement update and every merged motion step.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..data.recording import Recording, Stream
from ..errors import SettingsError
from ..estimation.particles import ParticleSet
from ..localization.particle import MCL, CalibratedUnicycle, MCLBelief, point_log_likelihood, reading_states
from ..models.motion import Unicycle
from ..models.sensors import RangeBearing
from .base import Pipeline, Result, Setting
from .odometry import HELD, odometry_stream, walk

SETTINGS = (
    Setting("particles", 1000, "", "initial particle count (and the KLD maximum)"),
    Setting(
        "init",
        "reading",
        "",
        "reading (uniform prior conditioned on the first reading), uniform (over the map's extent) or truth",
    ),
    Setting(
        "alpha", [0.02, 0.002, 0.002, 0.0005], "", "white input noise (a1 rad, a2 rad^2/m, a3 m, a4 m^2/rad)"
    ),
    Setting("calibrate", True, "", "speed/turn-rate scales and a correlated turn-rate error per particle"),
    Setting("lag", 0.2, "s", "dead time between a logged (held) command and the drive acting on it"),
    Setting("speed_scale", [0.9, 1.1], "", "speed scale k_v: uniform prior bounds"),
    Setting("turn_scale", [0.4, 1.2], "", "turn-rate scale k_w: uniform prior bounds"),
    Setting(
        "scale_walk", [0.002, 0.01], "1/sqrt(s)", "random-walk density of the speed and turn-rate scales"
    ),
    Setting("bias_std", 0.05, "rad/s", "stationary std of the correlated turn-rate error"),
    Setting("bias_tau", 2.0, "s", "correlation time of the turn-rate error"),
    Setting("pose_walk", [0.03, 0.01], "m/sqrt(s), rad/sqrt(s)", "pose diffusion (position, heading)"),
    Setting("range_std", 0.3, "m", "range noise standard deviation"),
    Setting("bearing_std", 0.03, "rad", "bearing noise standard deviation"),
    Setting(
        "p_outlier", 0.05, "", "probability that a reading is an outlier (uniform over the sensor's span)"
    ),
    Setting("max_range", 10.0, "m", "the sensor's range span for the outlier density"),
    Setting("margin", 1.0, "m", "margin around the landmarks' bounding box for the uniform prior"),
    Setting("resample_threshold", 0.5, "", "resample when ESS < threshold * particles"),
    Setting("kld", False, "", "KLD-adaptive particle count at resampling"),
    Setting("n_min", 300, "", "KLD minimum particle count"),
    Setting("alpha_fast", 0.1, "", "kidnapping recovery: fast likelihood average rate (0: no injection)"),
    Setting("alpha_slow", 0.002, "", "kidnapping recovery: slow likelihood average rate"),
    Setting("inject_ratio", 0.2, "", "inject only while w_fast < inject_ratio * w_slow"),
    Setting("merge_dt", 0.1, "s", "merge motion steps over at most this much data time"),
)


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Run MCL over ``rec``; see the module docstring."""
    if rec.landmarks is None or len(rec.landmarks) == 0 or "landmarks" not in rec:
        raise SettingsError(
            f"pf-localization needs a landmark map and a landmarks stream; {rec.name!r} lacks it"
        )
    odo = odometry_stream(rec)
    if odo not in ("velocity", "increments"):
        raise SettingsError(f"pf-localization reads velocity or increments odometry, not {odo!r}")
    n = _positive_int(settings["particles"], "particles")
    calibrate = settings["calibrate"]
    if not isinstance(calibrate, bool):
        raise SettingsError(f"calibrate must be true or false, got {calibrate!r}")
    lag = _number(settings["lag"], "lag")
    if lag and odo in HELD:
        moved = rec[odo]
        rec = replace(rec, streams={**rec.streams, odo: Stream(moved.t + lag, moved.fields)})
    lm = rec.landmarks
    mcl = MCL(
        extent=_extent(rec, float(settings["margin"])),
        resample_threshold=float(settings["resample_threshold"]),
        kld=bool(settings["kld"]),
        n_min=min(_positive_int(settings["n_min"], "n_min"), n),
        n_max=n,
        alpha_slow=float(settings["alpha_slow"]),
        alpha_fast=float(settings["alpha_fast"]),
        inject_ratio=float(settings["inject_ratio"]),
    )
    scales = [settings["speed_scale"], settings["turn_scale"]] if calibrate else [[1.0, 1.0], [1.0, 1.0]]
    extra = np.array([*scales, [0.0, 0.0]], dtype=float)
    if extra.shape != (3, 2) or not np.all(extra[:, 0] <= extra[:, 1]):
        raise SettingsError("speed_scale and turn_scale must be [low, high] bounds with low <= high")
    bias_std = _number(settings["bias_std"], "bias_std") if calibrate else 0.0
    walk_std = tuple(float(v) for v in settings["scale_walk"]) if calibrate else (0.0, 0.0)
    pose_walk = tuple(float(v) for v in settings["pose_walk"])
    belief = _initial(rec, mcl, n, settings["init"], extra, rng)
    model = CalibratedUnicycle(bias_tau=float(settings["bias_tau"]))
    base = Unicycle()
    sensor = RangeBearing()
    alpha = settings["alpha"]
    R = np.diag([float(settings["range_std"]) ** 2, float(settings["bearing_std"]) ** 2])
    p_out = float(settings["p_outlier"])
    density = 1.0 / (float(settings["max_range"]) * 2.0 * math.pi)
    merge_dt = float(settings["merge_dt"])
    stream = rec["landmarks"]
    ts, means, covs, sizes = [], [], [], []
    counters = {"measurements": 0, "unknown_ids": 0, "updates": 0, "resamplings": 0, "motion_steps": 0}
    u_sum, U_sum, t_start, t_last = np.zeros(2), np.zeros((2, 2)), None, None

    def record(t: float, b: MCLBelief) -> None:
        ts.append(t)
        means.append(b.mean()[:3])
        covs.append(b.cov()[:3, :3])
        sizes.append(b.particles.size)

    def flush(b: MCLBelief | None) -> MCLBelief | None:
        nonlocal u_sum, U_sum, t_start
        if t_start is None or b is None:
            u_sum, U_sum, t_start = np.zeros(2), np.zeros((2, 2)), None
            return b
        dt = t_last - t_start
        U = model.noise(u_sum, U_sum, dt, walk_std, bias_std, pose_walk)
        b = mcl.predict(b, model, np.array([*u_sum, dt, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), U, rng)
        counters["motion_steps"] += 1
        record(t_last, b)
        u_sum, U_sum, t_start = np.zeros(2), np.zeros((2, 2)), None
        return b

    for step in progress(walk(rec, odo, ("landmarks",)), desc="pf-localization"):
        if step.u is not None:
            u = step.u * step.dt if odo in HELD else step.u
            if t_start is not None and step.t - t_start > merge_dt:
                belief = flush(belief)
            if t_start is None:
                t_start = step.t - step.dt
            u_sum += u
            U_sum += base.input_noise(u, alpha)
            t_last = step.t
            continue
        ids, z = _readings(stream, step.index)
        rows = lm.index(ids)
        counters["measurements"] += len(ids)
        counters["unknown_ids"] += int(np.sum(rows < 0))
        known = rows >= 0
        if not np.any(known):
            continue
        belief = flush(belief)
        if belief is None:  # init=reading: the particles come from the first known reading
            first = np.flatnonzero(known)[0]
            states = reading_states(lm.xy[rows[first], :2], z[first], R, n, rng, extra)
            belief = MCLBelief(ParticleSet.uniform(states))
            record(step.t, belief)
            continue
        ll = point_log_likelihood(
            belief.particles.states, sensor, lm.xy[rows[known], :2], z[known], R, p_out, density
        )
        belief, _ = mcl.update(belief, ll, int(np.sum(known)))
        counters["updates"] += 1
        record(step.t, belief)  # the weighted posterior: resampling adds only sampling noise
        belief, did = mcl.resample(belief, rng, extra)
        counters["resamplings"] += int(did)
    belief = flush(belief)
    if not ts:
        raise SettingsError(f"recording {rec.name!r} has no odometry or measurements to run on")
    sizes = np.asarray(sizes)
    counters["particles_min"] = int(sizes.min())
    counters["particles_max"] = int(sizes.max())
    final = belief.mean()
    extra_metrics = {"particles_mean": float(sizes.mean()), **_convergence(rec, ts, means)}
    if calibrate:
        extra_metrics.update({"final_k_v": float(final[3]), "final_k_w": float(final[4])})
    return Result(
        np.asarray(ts),
        np.asarray(means),
        np.asarray(covs),
        counters=counters,
        extra_metrics=extra_metrics,
    )


def _initial(rec: Recording, mcl: MCL, n: int, init, extra, rng) -> MCLBelief | None:
    """The initial belief; None for ``reading`` (drawn at the first known reading)."""
    if init == "reading":
        return None
    if init == "uniform":
        return mcl.uniform(n, rng, extra)
    if init == "truth":
        if rec.groundtruth is None:
            raise SettingsError("init=truth needs ground truth in the recording")
        x0 = rec.groundtruth.planar[0]
        pose = x0 + rng.standard_normal((n, 3)) * np.array([0.05, 0.05, 0.02])
        states = np.column_stack([pose, rng.uniform(extra[:, 0], extra[:, 1], (n, len(extra)))])
        return MCLBelief(ParticleSet.uniform(states))
    raise SettingsError(f"init must be 'reading', 'uniform' or 'truth', got {init!r}")


def _extent(rec: Recording, margin: float) -> tuple[float, float, float, float]:
    """The simulator's world extent when recorded, else the landmarks' bounding box grown by ``margin``."""
    world = rec.metadata.get("world")
    if isinstance(world, dict) and "extent" in world:
        return tuple(float(v) for v in world["extent"])
    xy = rec.landmarks.xy[:, :2]
    lo, hi = xy.min(axis=0) - margin, xy.max(axis=0) + margin
    return (lo[0], hi[0], lo[1], hi[1])


def _readings(stream, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Ids (m,) and readings [range, bearing] (m, 2) of event ``i`` (one per event or ragged)."""
    row = stream.row(i)
    ids = np.atleast_1d(np.asarray(row["id"], dtype=np.int64))
    z = np.column_stack([np.atleast_1d(row["range"]), np.atleast_1d(row["bearing"])]).astype(float)
    return ids, z


def _convergence(rec: Recording, ts, means) -> dict:
    """Seconds from the start until the position error stays within 0.5 m (None when it never does)."""
    if rec.groundtruth is None:
        return {}
    t = np.asarray(ts)
    inside = (t >= rec.groundtruth.t[0]) & (t <= rec.groundtruth.t[-1])
    if not np.any(inside):
        return {}
    truth = rec.groundtruth.interpolate(t[inside]).planar
    err = np.hypot(*(np.asarray(means)[inside, :2] - truth[:, :2]).T)
    bad = np.flatnonzero(err > 0.5)
    if bad.size == 0:
        return {"converged_after_s": 0.0}
    if bad[-1] == err.size - 1:
        return {"converged_after_s": None}
    return {"converged_after_s": float(t[inside][bad[-1] + 1] - t[0])}


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
        raise SettingsError(f"setting {name} must be a non-negative number, got {value!r}")
    return float(value)


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value or value < 1:
        raise SettingsError(f"setting {name} must be a positive integer, got {value!r}")
    return int(value)


PIPELINE = Pipeline(
    "pf-localization",
    "Monte Carlo localization (particle filter, KLD-adaptive, kidnapping recovery) on a landmark map",
    SETTINGS,
    run,
)
