"""Pipeline ``beacon-pose``: a snapshot pose from range-bearing observations of two or more known landmarks.

At each observation time (an epoch) the latest observation of each known landmark within ``window``
seconds is used when at least ``min_landmarks`` landmarks are in it; an earlier one is carried into the
current body frame by the odometry since (the landmark's robot-relative point moved by the relative pose,
then restated as range and bearing: a virtual observation). The pose and its covariance come from
``locmap.positioning.beacon_pose.beacon_pose`` (closed-form Kabsch start, Gauss-Newton, robust loss); a fix
whose predicted position sigma (sqrt of the trace of its position covariance) exceeds ``max_position_sigma``
is refused: with two landmarks seen at nearly the same bearing the geometry cannot support it. The epoch
gathering (``landmark_epochs``) and the loop over epochs (``solve_epochs``) serve ``triangulation`` too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..data.recording import Recording
from ..errors import GeometryError, SettingsError
from ..geometry import se2
from ..positioning.beacon_pose import beacon_pose
from .base import Pipeline, Result, Setting
from .defaults import virtual_settings
from .kinds import NON_NEGATIVE, POSITIVE, Integer
from .odometry import odometry_stream
from .trilateration import dead_reckon_at

__all__ = ["Epoch", "LandmarkEpochs", "PIPELINE", "landmark_epochs", "run", "solve_epochs"]


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    obs = landmark_epochs(rec, settings, min_count=settings["min_landmarks"])
    loss = None if settings["loss"] == "none" else settings["loss"]
    sr0, sb0, odo, turn = (
        settings[k] for k in ("sigma_range", "sigma_bearing", "odometry_noise", "heading_noise")
    )

    def solve(e):
        sr = np.hypot(sr0, odo * e.travel)
        sb = e.bearing_sigma(sb0, odo, turn)
        return beacon_pose(e.landmarks, e.ranges, e.bearings, sr, sb, loss=loss)

    return solve_epochs(obs, solve, float(settings["max_position_sigma"]), progress, "beacon-pose")


def solve_epochs(obs: LandmarkEpochs, solve, max_sigma: float, progress, desc: str) -> Result:
    """The Result of ``solve(epoch) -> Fix`` (pose [x, y, theta]) over the gathered epochs ``obs``.

    An epoch whose fix the geometry refuses (GeometryError) or whose predicted position sigma (sqrt of the
    trace of the position covariance) exceeds ``max_sigma`` [m] is counted and left out.
    """
    t, mean, cov = [], [], []
    refused = too_uncertain = 0
    for e in progress(obs.epochs, total=len(obs.epochs), desc=desc):
        try:
            fix = solve(e)
        except GeometryError:
            refused += 1
            continue
        if np.sqrt(np.trace(fix.cov[:2, :2])) > max_sigma:
            too_uncertain += 1
            continue
        t.append(e.t)
        mean.append(fix.x)
        cov.append(fix.cov)
    counters = {
        **obs.counters,
        "epochs_solved": len(t),
        "geometry_refused": refused,
        "too_uncertain": too_uncertain,
    }
    extra = {"fraction_epochs_solved": len(t) / max(obs.counters["epochs"], 1)}
    n = len(t)
    return Result(
        np.asarray(t, dtype=float),
        np.asarray(mean).reshape(n, 3),
        np.asarray(cov).reshape(n, 3, 3),
        counters=counters,
        extra_metrics=extra,
    )


@dataclass(frozen=True)
class Epoch:
    """One snapshot: time ``t``; per landmark used its map position ``landmarks`` (m, 2), the ``ranges`` and
    ``bearings`` (m,) restated in the current body frame, the distance ``travel`` (m,) [m] and the time
    ``age`` (m,) [s] since each was observed, the pose ``earlier`` (m, 3) where it was observed in the
    current body frame and the bearing ``measured`` (m,) there."""

    t: float
    landmarks: np.ndarray
    ranges: np.ndarray
    bearings: np.ndarray
    travel: np.ndarray
    age: np.ndarray
    earlier: np.ndarray
    measured: np.ndarray

    def bearing_sigma(self, sigma: float, odometry_noise: float, heading_noise: float) -> np.ndarray:
        """Bearing noise ``(m,)`` [rad]: ``sigma`` [rad], the odometry's position error ``odometry_noise``
        [m/m] over ``travel`` seen from the range (at least 0.1 m) and its heading error ``heading_noise``
        [rad/s] over ``age``, added in quadrature."""
        drift = odometry_noise * self.travel / np.maximum(self.ranges, 0.1)
        return np.sqrt(sigma**2 + drift**2 + (heading_noise * self.age) ** 2)


@dataclass(frozen=True)
class LandmarkEpochs:
    """The ``epochs`` (list of Epoch) and the ``counters`` of how they were gathered."""

    epochs: list
    counters: dict


def landmark_epochs(rec: Recording, settings: dict, min_count: int) -> LandmarkEpochs:
    """Group a recording's ``landmarks`` observations into snapshot epochs, older ones moved by odometry."""
    window = settings["window"]
    if "landmarks" not in rec or rec.landmarks is None:
        raise SettingsError(f"recording {rec.name!r} has no landmark observations and landmark map")
    s = rec["landmarks"]
    rows = rec.landmarks.index(s["id"])
    known = np.flatnonzero(rows >= 0)
    moving = window > 0.0
    dr = (
        dead_reckon_at(rec, "landmarks", odometry_stream(rec, settings["odometry"] or None))
        if moving
        else None
    )
    points = np.column_stack([s["range"] * np.cos(s["bearing"]), s["range"] * np.sin(s["bearing"])])
    latest = np.full(len(rec.landmarks), -1)
    epochs = []
    times = s.t[known]
    last_at_time = np.r_[times[1:] != times[:-1], True] if len(known) else np.zeros(0, bool)
    for i, last in zip(known, last_at_time, strict=True):
        latest[rows[i]] = i
        if not last:
            continue
        recent = latest[latest >= 0]
        recent = np.sort(recent[s.t[i] - s.t[recent] <= window])
        if len(recent) < min_count:
            continue
        if moving:
            d = se2.relative(np.broadcast_to(dr.poses[i], (len(recent), 3)), dr.poses[recent])
            q = se2.transform_points(d, points[recent])
            travel = dr.travelled[i] - dr.travelled[recent]
        else:
            d, q, travel = np.zeros((len(recent), 3)), points[recent], np.zeros(len(recent))
        r, phi = np.hypot(q[:, 0], q[:, 1]), np.arctan2(q[:, 1], q[:, 0])
        lm = rec.landmarks.xy[rows[recent], :2]
        age = s.t[i] - s.t[recent]
        epochs.append(Epoch(float(s.t[i]), lm, r, phi, travel, age, d, s["bearing"][recent]))
    counters = {
        "observations": len(s),
        "unknown_landmark_ids": int(np.sum(rows < 0)),
        "epochs": int(np.sum(last_at_time)),
        "epochs_with_enough_landmarks": len(epochs),
    }
    return LandmarkEpochs(epochs, counters)


PIPELINE = Pipeline(
    "beacon-pose",
    "snapshot pose from range-bearing observations of two or more known landmarks",
    settings=(
        Setting(
            "window", 0.5, "s", "observations older than this before an epoch are not used", NON_NEGATIVE
        ),
        Setting("min_landmarks", 2, "", "distinct landmarks needed for a pose (at least 2)", Integer(ge=2)),
        Setting("sigma_range", 0.15, "m", "range noise", POSITIVE),
        Setting("sigma_bearing", 0.03, "rad", "bearing noise", POSITIVE),
        Setting(
            "odometry_noise",
            0.05,
            "m/m",
            "added to a virtual observation's noise per metre travelled",
            NON_NEGATIVE,
        ),
        Setting(
            "max_position_sigma",
            1.0,
            "m",
            "fixes whose predicted position sigma exceeds this are refused",
            POSITIVE,
        ),
        *virtual_settings(0.1, "virtual observations"),
    ),
    run=run,
)
