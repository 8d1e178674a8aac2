"""Pipeline ``ekf-slam``: EKF-SLAM (``locmap.slam.ekf_slam``) over a recording's odometry and point readings.

Readings come from a ``landmarks`` stream (MR.CLAM, the simulator: known association by id, ``association
=known``) or a ``detections`` stream (Victoria Park's trees: unknown association by gated nearest
neighbour). The motion model follows the odometry: velocity commands drive the unicycle, wheel travels the
differential drive, speed and steering the Ackermann car (``metadata["car"]``: wheelbase L, rear-left
encoder offset H, laser L + a ahead of the rear axle and b to the left: ``laser_offset``).

The map frame is the start pose (``init=origin``) unless ``init=truth``. SLAM observes only relative
geometry: with known association on MR.CLAM (surveyed landmarks) nothing in the data ties the map frame to
the Vicon frame, and anchoring it to the truth would score the truth, not the filter. So the map frame stays
the start pose, and the runner's ``ate_rmse_m`` (scored in the data frame) mostly measures where the start
pose lies in the Vicon frame; the aligned scores below are the meaningful ones, and the report's
``slam_aligned`` figure draws the path and the map after that alignment.

Settings left at ``null`` take the dataset's profile (``defaults.SLAM_PROFILES``); the values used are in
metrics.json under ``profile``. Beside the runner's scores (in the data frame), ``ate_aligned_rmse_m`` is the
position error after the SE(2) alignment of the whole path to the ground truth, ``landmark_rmse_m`` the map
error after aligning the estimated landmarks to the surveyed ones, and ``gnss_rmse_m`` the error against the
GPS fixes (outliers beyond ``gnss_outlier`` m after a first alignment dropped) where a ``gnss`` stream exists.
The estimated map is written to ``landmarks.csv`` (id, x, y, var_x, cov_xy, var_y; id -1 where unknown).
"""

from __future__ import annotations

import io
import math

import numpy as np
from matplotlib.figure import Figure

from ..data.recording import Recording
from ..errors import SettingsError
from ..evaluation.align import se2_alignment
from ..models.drives import Ackermann, DifferentialDrive
from ..models.motion import Unicycle
from ..models.sensors import RangeBearing
from ..plot import figures
from ..report.html import Section
from ..slam.ekf_slam import EkfSlam
from .base import Pipeline, Result
from .defaults import SLAM, SLAM_PROFILES
from .odometry import HELD, odometry_stream, walk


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
    return slam_result(rec, (ts, means, covs), (ids, xy, lcov), counters, s, float(settings["gnss_outlier"]))


# --- glue shared with the fastslam pipeline ----------------------------------------------------------------


def profile(rec: Recording, settings: dict) -> tuple[str, dict]:
    """The reading stream (``landmarks`` or ``detections``) and the settings with nulls from its profile."""
    kind = "detections" if "detections" in rec else "landmarks" if "landmarks" in rec else None
    if kind is None:
        raise SettingsError(f"recording {rec.name!r} has no landmarks or detections stream to map")
    chosen = SLAM_PROFILES[kind]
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


def readings(stream, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Ids (k,) (-1 without ids) and readings [range, bearing] (k, 2) of event ``i``."""
    row = stream.row(i)
    z = np.column_stack([np.atleast_1d(row["range"]), np.atleast_1d(row["bearing"])]).astype(float)
    ids = np.atleast_1d(np.asarray(row["id"], dtype=np.int64)) if "id" in row else np.full(len(z), -1)
    return ids, z


def ranged_readings(stream, i: int, s: dict, counters: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``readings`` of event ``i`` and the mask of those within [min_range, max_range]; counts them and the
    out-of-range ones in ``counters``."""
    labels, Z = readings(stream, i)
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


def slam_result(rec: Recording, path, landmarks, counters: dict, s: dict, gnss_outlier: float) -> Result:
    """The Result of a filter SLAM run: ``path`` (times, pose means, pose covariances) at its epochs, the
    map ``landmarks`` (ids, xy, 2x2 covariances) as landmarks.csv, scored by ``evaluate_series`` with the
    uncertainty section."""
    t, mean, cov = (np.asarray(a) for a in path)
    ids, xy, lcov = landmarks
    extra, sections, errors = evaluate_series(rec, t, mean, ids, xy, gnss_outlier)
    extra["loop_closures"], extra["loop_closure_corrections"], section = uncertainty_section(t, cov, errors)
    sections.append(section)
    return Result(
        t,
        mean,
        cov,
        counters=counters,
        sections=sections,
        files={"landmarks.csv": landmarks_csv(ids, xy, lcov)},
        extra_metrics={"profile": s, **extra},
    )


def landmarks_csv(ids, xy, covs) -> bytes:
    """``id,x,y,var_x,cov_xy,var_y`` rows [m, m^2] of a landmark map."""
    buf = io.StringIO()
    buf.write("id,x,y,var_x,cov_xy,var_y\n")
    for i, p, c in zip(ids, xy, covs, strict=True):
        buf.write(f"{int(i)},{p[0]:.6f},{p[1]:.6f},{c[0, 0]:.6e},{c[0, 1]:.6e},{c[1, 1]:.6e}\n")
    return buf.getvalue().encode()


def evaluate(rec: Recording, t, mean, ids, xy, gnss_outlier: float) -> tuple[dict, list[Section]]:
    """(scores, report sections) of ``evaluate_series``."""
    return evaluate_series(rec, t, mean, ids, xy, gnss_outlier)[:2]


def evaluate_series(
    rec: Recording, t, mean, ids, xy, gnss_outlier: float
) -> tuple[dict, list[Section], tuple]:
    """Aligned trajectory and map errors against what the recording offers (module docstring), a figure
    of the aligned path and map in the reference frame, and the aligned position errors over time (times,
    errors [m]) against the GPS or the ground truth (empty arrays without either).

    The figure's alignment is the GPS one where there is a ``gnss`` stream, else the path's onto the ground
    truth, else (MR.CLAM Dataset1: landmarks surveyed, no robot truth) the map's onto the surveyed landmarks.
    ``landmark_errors_m`` gives each scored landmark's error (by id) after the map alignment.
    """
    out, paragraphs = {}, []
    frame, truth, lm_true = None, None, None  # frame: (2x2 rotation, translation, what it aligns to)
    errors = (np.zeros(0), np.zeros(0))
    if rec.groundtruth is not None:
        inside = (t >= rec.groundtruth.t[0]) & (t <= rec.groundtruth.t[-1])
        if np.count_nonzero(inside) >= 2:
            truth = rec.groundtruth.interpolate(t[inside]).planar
            Rz, tr = _align2(mean[inside, :2], truth[:, :2])
            err = np.hypot(*(mean[inside, :2] @ Rz.T + tr - truth[:, :2]).T)
            out["ate_aligned_rmse_m"] = float(np.sqrt(np.mean(err**2)))
            frame, errors = (Rz, tr, "the path onto the ground truth"), (t[inside], err)
    if rec.landmarks is not None:
        lm_true = rec.landmarks.xy[:, :2]
        rows = rec.landmarks.index(ids) if len(ids) else np.zeros(0, dtype=np.int64)
        ok = rows >= 0
        if np.count_nonzero(ok) >= 2:
            Rz, tr = _align2(xy[ok], lm_true[rows[ok]])
            err = np.hypot(*(xy[ok] @ Rz.T + tr - lm_true[rows[ok]]).T)
            out["landmark_rmse_m"] = float(np.sqrt(np.mean(err**2)))
            out["landmarks_scored"] = int(np.count_nonzero(ok))
            out["landmark_errors_m"] = {
                str(int(i)): round(float(e), 4) for i, e in zip(ids[ok], err, strict=True)
            }
            paragraphs.append(
                f"Map error after aligning the {out['landmarks_scored']} estimated landmarks to the surveyed "
                f"ones: RMSE {out['landmark_rmse_m']:.3f} m, largest {err.max():.3f} m "
                f"(landmark {int(ids[ok][np.argmax(err)])})."
            )
            if frame is None:
                frame = (Rz, tr, "the map onto the surveyed landmarks")
    if "gnss" in rec and len(rec["gnss"]):
        gnss, Rz, tr, fixes, fix_errors = _gnss_error(rec, t, mean, gnss_outlier)
        out.update(gnss)
        if gnss:
            frame, truth, errors = (Rz, tr, "the path onto the GPS fixes"), fixes[:, 1:], fix_errors
            paragraphs.append(
                f"GPS error after SE(2) alignment: RMSE {out['gnss_rmse_m']:.2f} m over "
                f"{out['gnss_fixes_scored']} fixes ({out['gnss_fixes_dropped']} outliers dropped)."
            )
    if frame is None:
        return out, [], errors
    Rz, tr, what = frame
    paragraphs.insert(
        0,
        "The map frame is the start pose: with known association nothing anchors it to the reference, so the "
        f"path and the map are drawn after the SE(2) alignment of {what}, and the scores that matter are the "
        "aligned ones (ate_aligned_rmse_m, landmark_rmse_m, gnss_rmse_m), not the runner's ate_rmse_m.",
    )
    gps = what.endswith("GPS fixes")
    fig = figures.trajectory(
        {"estimate (aligned)": mean[:, :2] @ Rz.T + tr},
        None if gps else truth,
        None,
        lm_true,
        title="Aligned path and map against the reference",
    )
    ax = fig.axes[0]
    if gps:  # intermittent fixes: points, not a line across the gaps
        ax.plot(truth[:, 0], truth[:, 1], ".", color="k", ms=1.5, label="GPS fixes scored")
    if len(xy):
        est = xy @ Rz.T + tr
        ax.plot(est[:, 0], est[:, 1], "x", color="C3", ms=5, label="estimated landmarks (aligned)")
    ax.legend(loc="best", fontsize=8)
    section = Section(
        "SLAM against the reference", paragraphs, figures=[("slam_aligned", fig, "Aligned path and map")]
    )
    return out, [section], errors


def uncertainty_section(
    t, cov, errors=None, drop: float = 0.5, window: float = 60.0
) -> tuple[int, list[dict], Section]:
    """The position uncertainty sqrt(var x + var y) [m] over time, and the loop closures: its peaks (the
    largest within +-``window`` s) after which it falls below ``1 - drop`` of the peak within ``window`` s.

    Each closure's correction: the sigma at the peak and ``window`` s after the fall, and where ``errors``
    (times, aligned position errors [m] against the GPS or the truth) are given, their mean over the
    ``window`` s before the fall and the ``window`` s after it. Returns (count, closures, section).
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
        if errors is not None and len(errors[0]):
            te, e = errors
            before = e[(te >= grid[fall] - window) & (te < grid[fall])]
            after = e[(te >= grid[fall]) & (te < grid[fall] + window)]
            c["error_before_m"] = float(before.mean()) if len(before) else None
            c["error_after_m"] = float(after.mean()) if len(after) else None
        closures.append(c)
    fig = Figure(figsize=(8, 3.5))
    ax = fig.add_subplot()
    ax.plot(t - t[0], sigma, lw=0.8, label="position sigma")
    ax.plot(grid[peaks] - t[0], s[peaks], "rv", ms=5, label="loop closures")
    if errors is not None and len(errors[0]):
        ax.plot(errors[0] - t[0], errors[1], ".", color="C2", ms=2, label="aligned error vs reference")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("[m]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    text = (
        "The position uncertainty grows while the robot explores and collapses when it re-observes old "
        f"landmarks: {len(peaks)} peaks followed by a fall of more than {100 * drop:.0f}% within "
        f"{window:.0f} s. The table gives each closure's sigma and the aligned error against the reference "
        f"in the {window:.0f} s before and after the fall."
    )

    def fmt(v):
        return "-" if v is None else f"{v:.2f}"

    rows = [
        ["peak t [s]", "fall t [s]", "sigma peak [m]", "sigma after [m]", "error before [m]", "after [m]"]
    ]
    rows += [
        [
            f"{c['t_s']:.0f}",
            f"{c['fall_t_s']:.0f}",
            fmt(c["sigma_peak_m"]),
            fmt(c["sigma_after_m"]),
            fmt(c.get("error_before_m")),
            fmt(c.get("error_after_m")),
        ]
        for c in closures
    ]
    section = Section("Loop closures", [text], tables=[rows], figures=[("slam_sigma", fig, "Position sigma")])
    return len(peaks), closures, section


def _gnss_error(rec: Recording, t, mean, outlier: float):
    """GPS RMSE after an SE(2) alignment refit without fixes farther than ``outlier`` m: (scores, 2x2
    rotation, translation, fixes kept as (k, 3) [t, x, y], their (times, errors)); the scores are empty where
    too few fixes fall in the run."""
    g = rec["gnss"]
    keep = (g.t >= t[0]) & (g.t <= t[-1])
    if np.count_nonzero(keep) < 3:
        return {}, None, None, None, None
    fixes = np.asarray(g["xyz"], dtype=float)[keep, :2]
    est = np.column_stack([np.interp(g.t[keep], t, mean[:, 0]), np.interp(g.t[keep], t, mean[:, 1])])
    good = np.ones(len(fixes), dtype=bool)
    for _ in range(3):
        Rz, tr = _align2(est[good], fixes[good])
        err = np.hypot(*(est @ Rz.T + tr - fixes).T)
        good = err <= outlier
        if np.count_nonzero(good) < 3:
            return {}, None, None, None, None
    out = {
        "gnss_rmse_m": float(np.sqrt(np.mean(err[good] ** 2))),
        "gnss_fixes_scored": int(np.count_nonzero(good)),
        "gnss_fixes_dropped": int(np.count_nonzero(~good)),
    }
    tf = g.t[keep][good]
    return out, Rz, tr, np.column_stack([tf, fixes[good]]), (tf, err[good])


def _align2(src, dst) -> tuple[np.ndarray, np.ndarray]:
    """The 2x2 rotation and translation aligning points ``src`` (N, 2) onto ``dst`` (N, 2)."""
    R3, t3 = se2_alignment(
        np.column_stack([src, np.zeros(len(src))]), np.column_stack([dst, np.zeros(len(dst))])
    )
    return R3[:2, :2], t3[:2]


PIPELINE = Pipeline(
    "ekf-slam",
    "EKF-SLAM: pose and landmarks in one Gaussian, known or gated nearest-neighbour association",
    settings=SLAM,
    run=run,
)
