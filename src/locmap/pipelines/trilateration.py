"""Pipeline ``trilateration``: snapshot trilateration from ranges to known beacons, with virtual beacons and
a self-calibrated range model.

At every range event (an epoch) the latest range to each beacon within ``window`` seconds is used when at
least ``min_beacons`` beacons are in it; ranges taken earlier become virtual beacons, moved by the
odometry since (``locmap.positioning.virtual``). The ranges' systematic error is a parameter of the range
model, r = scale |p - b| + offset, estimated with the odometry frame's heading offset and every epoch's
position by one joint least-squares calibration over the run (``locmap.positioning.calibration``, no ground
truth); each epoch is then fixed alone by Gauss-Newton trilateration with that model and a robust loss.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..data.recording import Recording
from ..errors import GeometryError, SettingsError
from ..geometry import se2
from ..models.motion import Unicycle, velocity_increment
from ..positioning.beacon_pose import align_points
from ..positioning.calibration import calibrate_ranges
from ..positioning.trilateration import trilaterate
from ..positioning.virtual import virtual_beacons
from .base import Pipeline, Result, Setting
from .defaults import LOSS, ODOMETRY
from .kinds import FLAG, NON_NEGATIVE, POSITIVE, Choice, Integer
from .odometry import odometry_stream, walk

__all__ = ["DeadReckoning", "PIPELINE", "RANGE_MODELS", "dead_reckon_at", "run"]

RANGE_MODELS = {"scale+offset": ("scale", "offset"), "scale": ("scale",), "offset": ("offset",), "none": ()}


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Trilaterate ``rec``'s range epochs; see the module docstring."""
    window, min_beacons = settings["window"], settings["min_beacons"]
    if "beacons" not in rec or rec.beacons is None:
        raise SettingsError(f"recording {rec.name!r} has no beacon ranges and beacon map")
    stream = rec["beacons"]
    dr = dead_reckon_at(rec, "beacons", odometry_stream(rec, settings["odometry"] or None))
    rows = rec.beacons.index(stream["id"])
    known = np.flatnonzero(rows >= 0)
    epochs = _epochs(stream.t, rows, known, window, min_beacons, len(rec.beacons))
    counters = {
        "ranges": len(stream),
        "unknown_beacon_ids": int(np.sum(rows < 0)),
        "epochs": len(known),
        "epochs_with_enough_beacons": len(epochs),
    }
    if len(epochs) < 3:
        raise SettingsError(
            f"recording {rec.name!r}: fewer than 3 epochs with {min_beacons} beacons in {window} s"
        )
    ep = _EpochArrays.of(rec, rows, epochs, dr, settings)
    cal = _calibration(rec, ep, dr, settings)
    sigma_hat = cal.sigma if settings["estimate_sigma"] else settings["sigma"]
    ep = replace(ep, sig=np.sqrt(sigma_hat**2 + (settings["odometry_noise"] * ep.travel) ** 2))
    t, mean, cov, failed = _fixes(ep, cal, settings, progress)
    counters.update(epochs_solved=len(t), geometry_refused=failed, calibration_iterations=cal.iterations)
    sd = np.sqrt(np.diag(cal.cov))
    extra = {
        "fraction_epochs_solved": len(t) / max(len(known), 1),
        "range_scale": cal.scale,
        "range_offset_m": cal.offset,
        "heading_offset_rad": cal.heading,
        "range_sigma_m": cal.sigma,
    }
    for name, s in zip(cal.estimated, sd, strict=True):
        extra[f"{name}_sd"] = float(s)
    return Result(
        np.asarray(t), np.asarray(mean), np.asarray(cov), ("x", "y"), counters=counters, extra_metrics=extra
    )


@dataclass(frozen=True)
class _EpochArrays:
    """The K epochs' ranges ``z`` (K, M) (NaN-padded), beacons ``b`` (K, M, 2), each range's pose relative
    to the epoch's ``d`` (K, M, 3) and the travel since it ``travel`` (K, M) [m], its sigma ``sig`` (K, M),
    the epochs' odometry headings ``heading`` (K,) and positions ``xy_dr`` (K, 2), and times ``t`` (K,)."""

    z: np.ndarray
    b: np.ndarray
    d: np.ndarray
    travel: np.ndarray
    sig: np.ndarray
    heading: np.ndarray
    xy_dr: np.ndarray
    t: np.ndarray

    @classmethod
    def of(cls, rec: Recording, rows, epochs, dr: DeadReckoning, settings: dict) -> _EpochArrays:
        stream = rec["beacons"]
        K, M = len(epochs), max(len(e) for _, e in epochs)
        z = np.full((K, M), np.nan)
        b = np.zeros((K, M, 2))
        d = np.zeros((K, M, 3))
        travel = np.zeros((K, M))
        for k, (i, used) in enumerate(epochs):
            n = len(used)
            z[k, :n] = stream["range"][used]
            b[k, :n] = rec.beacons.xy[rows[used], :2]
            d[k, :n] = se2.relative(np.broadcast_to(dr.poses[i], (n, 3)), dr.poses[used])
            travel[k, :n] = dr.travelled[i] - dr.travelled[used]
        at = [i for i, _ in epochs]
        sig = np.sqrt(settings["sigma"] ** 2 + (settings["odometry_noise"] * travel) ** 2)
        return cls(z, b, d, travel, sig, dr.poses[at, 2], dr.poses[at, :2], stream.t[at])


def _calibration(rec: Recording, ep: _EpochArrays, dr: DeadReckoning, settings: dict):
    """The joint range-model and heading calibration (``calibrate_ranges``), started from each epoch
    trilaterated as if the robot had stood still and the odometry frame's heading aligned to them."""
    first = np.full((len(ep.z), 2), np.nan)
    for k in range(len(ep.z)):
        m = np.isfinite(ep.z[k])
        try:
            first[k] = trilaterate(ep.b[k, m], ep.z[k, m], ep.sig[k, m], tol=1e-8).x
        except GeometryError:
            continue
    ok = np.all(np.isfinite(first), axis=1)
    if ok.sum() < 3:
        raise SettingsError(f"recording {rec.name!r}: fewer than 3 epochs could be trilaterated")
    al = align_points(ep.xy_dr[ok], first[ok])
    heading0 = float(np.arctan2(al.R[1, 0], al.R[0, 0]))
    estimate = (*RANGE_MODELS[settings["range_model"]], "heading")
    return calibrate_ranges(
        ep.b[ok],
        ep.z[ok],
        ep.sig[ok],
        first[ok],
        earlier=ep.d[ok],
        headings=ep.heading[ok],
        estimate=estimate,
        heading0=heading0,
    )


def _fixes(ep: _EpochArrays, cal, settings: dict, progress):
    """(times, positions, covariances, refused count) of every epoch fixed alone with the calibration."""
    t, mean, cov = [], [], []
    failed = 0
    loss = settings["loss"] if settings["loss"] != "none" else None
    K = len(ep.z)
    for k in progress(range(K), total=K, desc="trilateration"):
        m = np.isfinite(ep.z[k])
        vb = virtual_beacons(ep.b[k, m], ep.d[k, m], ep.heading[k] + cal.heading)
        try:
            fix = trilaterate(
                vb, ep.z[k, m], ep.sig[k, m], scale=cal.scale, offset=cal.offset, loss=loss, tol=1e-8
            )
        except GeometryError:
            failed += 1
            continue
        t.append(ep.t[k])
        mean.append(fix.x)
        cov.append(fix.cov)
    return t, mean, cov, failed


@dataclass(frozen=True)
class DeadReckoning:
    """Odometry poses ``poses`` (N, 3) in the odometry frame (starting at the origin, heading 0) and the
    distance ``travelled`` (N,) [m] since the start, at each event of one measurement stream."""

    poses: np.ndarray
    travelled: np.ndarray


def dead_reckon_at(rec: Recording, stream: str, odometry: str) -> DeadReckoning:
    """Integrate ``odometry`` (increments or held velocities) by the unicycle model; sample at ``stream``."""
    if odometry not in ("increments", "velocity"):
        raise SettingsError(f"trilateration reads increments or velocity odometry, not {odometry!r}")
    model = Unicycle()
    n = len(rec[stream])
    poses, travelled = np.zeros((n, 3)), np.zeros(n)
    pose, dist = np.zeros(3), 0.0
    for step in walk(rec, odometry, (stream,)):
        if step.u is None:
            poses[step.index], travelled[step.index] = pose, dist
            continue
        u = step.u if odometry == "increments" else velocity_increment(step.u[0], step.u[1], step.dt)
        pose = model.f(pose, u)
        dist += abs(float(u[0]))
    return DeadReckoning(poses, travelled)


def _epochs(t, rows, known, window, min_beacons, n_beacons):
    """(event index, indices of the latest range to each beacon within ``window`` before it) per epoch."""
    out = []
    latest = np.full(n_beacons, -1)
    for i in known:
        latest[rows[i]] = i
        recent = latest[(latest >= 0)]
        recent = recent[t[i] - t[recent] <= window]
        if len(recent) >= min_beacons:
            out.append((int(i), np.sort(recent)))
    return out


PIPELINE = Pipeline(
    "trilateration",
    "snapshot trilateration from beacon ranges with virtual beacons and a self-calibrated range model",
    settings=(
        Setting("window", 5.0, "s", "ranges older than this before an epoch are not used", POSITIVE),
        Setting("min_beacons", 3, "", "distinct beacons needed for a fix", Integer(ge=3)),
        Setting("sigma", 0.5, "m", "range noise before it is estimated", POSITIVE),
        Setting(
            "estimate_sigma",
            True,
            "",
            "use the calibration's robust residual spread as the range noise",
            FLAG,
        ),
        Setting(
            "odometry_noise",
            0.02,
            "m/m",
            "added to a virtual beacon's sigma per metre travelled since",
            NON_NEGATIVE,
        ),
        Setting(
            "range_model",
            "scale+offset",
            "",
            "range error parameters to calibrate: scale+offset, scale, offset, none",
            Choice(*RANGE_MODELS),
        ),
        Setting("loss", "huber", "", "robust loss of each fix: none, huber or cauchy", LOSS),
        Setting("odometry", "", "", "odometry stream (default: the recording's first)", ODOMETRY),
    ),
    run=run,
)
