"""Pipeline ``ekf-slam``: EKF-SLAM (``locmap.slam.ekf_slam``) over a recording's odometry and point readings.

Readings come from a ``landmarks`` stream (MR.CLAM, the simulator: known association by id, ``association
=known``) or a ``detections`` stream (Victoria Park's trees: unknown association by gated nearest
neighbour). The motion model follows the odometry: velocity commands drive the unicycle, wheel travels the
differential drive, speed and steering the Ackermann car (``metadata["car"]``: wheelbase L, rear-left
encoder offset H, laser L + a ahead of the rear axle and b to the left: ``laser_offset``).

The map frame is the start pose (``init=origin``) unless ``init=truth``. SLAM observes only relative
geometry: with known association on MR.CLAM (surveyed landmarks) nothing in the data ties the map frame to
the Vicon frame, and anchoring it to the truth would score the truth, not the filter. So the Result declares
its frame ``slam`` with alignment ``se2``: the runner scores the path after its SE(2) fit to the ground
truth (``ate_rmse_m``, no NEES), the map after its SE(2) fit to the surveyed landmarks (``landmark_rmse_m``)
and, without ground truth, the path against the GPS fixes (``gnss_rmse_m``, outliers beyond
``gnss_outlier`` m dropped). With ``init=truth`` the frame is the data's and NEES is scored.

Settings left at ``null`` take the reading stream's defaults (``defaults.SLAM_BY_STREAM``) unless the
platform profile gives them (``locmap.pipelines.profiles``: the range-bearing sensor's noise, MR.CLAM's
camera as ekf-localization models it, its correlated range errors added as white noise); the values used are
in metrics.json under ``profile``. The estimated map is written to ``landmarks.csv`` (id, x, y, var_x, cov_xy,
var_y; id -1 where unknown).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from ..data.recording import LandmarkMap, Recording
from ..errors import SettingsError
from ..models.drives import Ackermann, DifferentialDrive
from ..models.motion import Unicycle
from ..models.sensors import RangeBearing
from ..report.html import Section
from ..slam.ekf_slam import EkfSlam
from .base import Pipeline, Result
from .defaults import SLAM, SLAM_BY_STREAM
from .odometry import HELD, odometry_stream, walk
from .readings import event_readings

__all__ = [
    "Motion",
    "PIPELINE",
    "association",
    "initial_pose",
    "laser_offset",
    "profile",
    "ranged_readings",
    "run",
    "slam_result",
    "uncertainty_section",
]


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Run EKF-SLAM over ``rec``; see the module docstring."""
    kind, s = profile(rec, settings)
    motion = Motion(rec, s)
    sensor = RangeBearing(offset=laser_offset(rec))
    R = np.diag([s["range_std"] ** 2, s["bearing_std"] ** 2])
    pose0 = initial_pose(rec, settings["init"])
    slam = EkfSlam(pose0, np.diag([1e-9, 1e-9, 1e-9]), sensor, R)
    stream = rec[kind]
    known = s["association"] == "known"
    fov = math.pi if kind == "detections" else 2.0 * math.pi
    counters = dict.fromkeys(
        ("readings", "out_of_range", "unknown_ids", "updates", "gated_out", "new", "discarded", "removed"), 0
    )
    ts, means, covs, last = [], [], [], -math.inf

    for step in progress(walk(rec, motion.stream, (kind,)), desc="ekf-slam"):
        if step.u is not None:
            u, U = motion.step(step)
            slam.predict(motion.model, u, U)
            if step.t - last < 0.1:
                continue
        else:
            labels, Z, inside = ranged_readings(stream, step.index, s, counters)
            if known:
                counters["unknown_ids"] += int(np.count_nonzero(inside & (labels < 0)))
                used, new, rejected = slam.observe_known(labels[inside], Z[inside], gate=s["gate"])
                counters["updates"] += used
                counters["new"] += new
                counters["gated_out"] += rejected
            else:
                a = slam.observe_unknown(Z[inside], **association(s, fov), method=settings["method"])
                counters["updates"] += a.matched
                counters["new"] += int(np.count_nonzero(a.new))
                counters["discarded"] += a.discarded
                counters["removed"] += a.removed
        ts.append(step.t)
        means.append(slam.pose)
        covs.append(slam.pose_cov)
        last = step.t
    if not ts:
        raise SettingsError(f"recording {rec.name!r} has no odometry or readings to run on")
    counters["landmarks"] = slam.size
    ids, xy, lcov = slam.labels, slam.landmarks, slam.landmark_covs
    if not known:
        ok = slam.hits >= s["confirm"]
        ids, xy, lcov = ids[ok], xy[ok], lcov[ok]
        counters["landmarks_confirmed"] = int(np.count_nonzero(ok))
    return slam_result(rec, (ts, means, covs), (ids, xy, lcov), counters, s, settings)


# --- glue shared with the fastslam pipeline ----------------------------------------------------------------


def profile(rec: Recording, settings: dict) -> tuple[str, dict]:
    """The reading stream (``landmarks`` or ``detections``) and the settings with nulls from its profile."""
    kind = "detections" if "detections" in rec else "landmarks" if "landmarks" in rec else None
    if kind is None:
        raise SettingsError(f"recording {rec.name!r} has no landmarks or detections stream to map")
    chosen = SLAM_BY_STREAM[kind]
    s = {k: (chosen[k] if v is None else v) for k, v in settings.items() if k in chosen}
    if kind == "detections" and s["association"] == "known":
        raise SettingsError("the detections stream has no ids: use association=unknown")
    return kind, s


class Motion:
    """The recording's odometry as (model, u, U) per walk step: unicycle, differential drive or Ackermann."""

    def __init__(self, rec: Recording, s: dict):
        self.stream = odometry_stream(rec)
        self.s = s
        if self.stream == "speed_steering":
            car = rec.metadata.get("car")
            if not isinstance(car, dict) or not {"L", "H"} <= set(car):
                raise SettingsError(f"recording {rec.name!r}: speed_steering needs metadata car L and H")
            self.model = Ackermann(wheelbase=float(car["L"]), encoder_offset=float(car["H"]))
        elif self.stream == "wheels":
            if "wheel_base" not in rec.metadata:
                raise SettingsError(f"recording {rec.name!r}: wheel odometry needs metadata wheel_base")
            self.model = DifferentialDrive(float(rec.metadata["wheel_base"]))
        elif self.stream in ("velocity", "increments"):
            self.model = Unicycle()
        else:
            raise SettingsError(f"{self.stream!r} odometry is not supported by the SLAM pipelines")

    def step(self, step) -> tuple[np.ndarray, np.ndarray]:
        """The model input u and its covariance U over one walk step."""
        s = self.s
        if self.stream == "speed_steering":
            u = self.model.from_velocity(step.u[0], step.u[1], step.dt)
            return u, self.model.input_noise(u, s["k_encoder"], s["steering_std"])
        if self.stream == "wheels":
            return step.u, self.model.input_noise(step.u, s["k_wheel"], floor=1e-12)
        u = step.u * step.dt if self.stream in HELD else step.u
        return u, self.model.input_noise(u, s["alpha"])


def laser_offset(rec: Recording) -> np.ndarray:
    """The range-bearing sensor's mounting [x, y, theta] on the robot: Victoria Park's (L + a, b, 0), else 0.

    info.txt's drawing is not shipped; the data place the laser a = 0.95 m ahead of the front axle: read as
    offsets from the rear axle, (a, b) lose most GPS fixes beyond 10 m over the first 300 s, start 60% more
    landmarks and leave four times as many tree readings ambiguous (``locmap.data.loaders.victoria_park``).
    """
    car = rec.metadata.get("car")
    if isinstance(car, dict) and {"a", "b", "L"} <= set(car):
        return np.array([float(car["L"]) + float(car["a"]), float(car["b"]), 0.0])
    return np.zeros(3)


def initial_pose(rec: Recording, init) -> np.ndarray:
    """The start pose: the origin of the map frame, or the ground truth's first pose (``init=truth``)."""
    if init == "origin":
        return np.zeros(3)
    if rec.groundtruth is None:
        raise SettingsError("init=truth needs ground truth in the recording")
    return rec.groundtruth.interpolate(np.array([rec.span[0]])).planar[0]


def ranged_readings(stream, i: int, s: dict, counters: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``readings`` of event ``i`` and the mask of those within [min_range, max_range]; counts them and the
    out-of-range ones in ``counters``."""
    labels, Z = event_readings(stream, i)
    inside = (Z[:, 0] >= s["min_range"]) & (Z[:, 0] <= s["max_range"])
    counters["readings"] += len(Z)
    counters["out_of_range"] += int(np.count_nonzero(~inside))
    return labels, Z, inside


def association(s: dict, fov: float) -> dict:
    """The association settings of ``observe_unknown`` (EKF-SLAM's and FastSLAM's) from the profile ``s``."""
    return {
        "gate": s["gate"],
        "new_gate": s["new_gate"],
        "confirm": s["confirm"],
        "max_misses": s["max_misses"],
        "patience": s["patience"],
        "max_range": s["max_range"],
        "fov": fov,
    }


def slam_result(rec: Recording, path, landmarks, counters: dict, s: dict, settings: dict) -> Result:
    """The Result of a filter SLAM run: ``path`` (times, pose means, pose covariances) at its epochs and the
    map ``landmarks`` (ids, xy, 2x2 covariances), in the start pose's frame (scored after an SE(2) alignment)
    or, with ``init=truth``, in the data frame; with the loop-closure section."""
    t, mean, cov = (np.asarray(a) for a in path)
    ids, xy, lcov = landmarks
    closures, corrections, section = uncertainty_section(t, cov)
    anchored = settings["init"] == "truth"
    return Result(
        t,
        mean,
        cov,
        frame="map" if anchored else "slam",
        alignment="none" if anchored else "se2",
        landmarks=LandmarkMap(ids, np.asarray(xy).reshape(-1, 2), np.asarray(lcov).reshape(-1, 2, 2)),
        scoring={"gnss_outlier_m": float(settings["gnss_outlier"])},
        counters=counters,
        sections=[section],
        extra_metrics={"profile": s, "loop_closures": closures, "loop_closure_corrections": corrections},
    )


def uncertainty_section(t, cov, drop: float = 0.5, window: float = 60.0) -> tuple[int, list[dict], Section]:
    """The position uncertainty sqrt(var x + var y) [m] over time, and the loop closures: its peaks (the
    largest within +-``window`` s) after which it falls below ``1 - drop`` of the peak within ``window`` s.

    Each closure's correction: the sigma at the peak and ``window`` s after the fall. Returns (count,
    closures, section).
    """
    sigma = np.sqrt(cov[:, 0, 0] + cov[:, 1, 1])
    grid = np.arange(t[0], t[-1], 1.0)
    s = np.interp(grid, t, sigma)
    w = int(window)
    peaks = [
        k
        for k in range(len(s) - 1)
        if s[k] >= s[max(0, k - w) : k + w + 1].max() and s[k + 1 : k + w + 1].min() < (1.0 - drop) * s[k]
    ]
    closures = []
    for k in peaks:
        fall = k + 1 + int(np.argmax(s[k + 1 : k + w + 1] < (1.0 - drop) * s[k]))
        c = {
            "t_s": float(grid[k] - t[0]),
            "fall_t_s": float(grid[fall] - t[0]),
            "sigma_peak_m": float(s[k]),
            "sigma_after_m": float(s[min(fall + w, len(s) - 1)]),
        }
        closures.append(c)
    fig = Figure(figsize=(8, 3.5))
    ax = fig.add_subplot()
    ax.plot(t - t[0], sigma, lw=0.8, label="position sigma")
    ax.plot(grid[peaks] - t[0], s[peaks], "rv", ms=5, label="loop closures")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("[m]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    text = (
        "The position uncertainty grows while the robot explores and collapses when it re-observes old "
        f"landmarks: {len(peaks)} peaks followed by a fall of more than {100 * drop:.0f}% within "
        f"{window:.0f} s. The table gives each closure's sigma at the peak and {window:.0f} s after the fall."
    )
    rows = [["peak t [s]", "fall t [s]", "sigma peak [m]", "sigma after [m]"]]
    rows += [
        [f"{c['t_s']:.0f}", f"{c['fall_t_s']:.0f}", f"{c['sigma_peak_m']:.2f}", f"{c['sigma_after_m']:.2f}"]
        for c in closures
    ]
    section = Section("Loop closures", [text], tables=[rows], figures=[("slam_sigma", fig, "Position sigma")])
    return len(peaks), closures, section


PIPELINE = Pipeline(
    "ekf-slam",
    "EKF-SLAM: pose and landmarks in one Gaussian, known or gated nearest-neighbour association",
    settings=SLAM,
    run=run,
)
