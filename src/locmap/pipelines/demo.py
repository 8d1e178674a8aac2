"""``locmap demo``: a simulated robot among landmarks with the EKF and a particle filter on it, UMBmark
odometry calibration, the chapter's sonar fusion example, the linear Kalman filter and smoother, and the
report that shows them; no data needed, under a minute."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..data.formats.tum import format_tum
from ..data.sim import demo_scenario
from ..data.trajectory import Trajectory
from ..evaluation.consistency import chi2_interval
from ..plot import figures
from ..report.html import Section, write_report
from . import estimate
from .base import Result
from .demo_linear import linear_section
from .demo_sonar import sonar_section
from .demo_umbmark import umbmark_section
from .runner import score_result, staging, write_json

__all__ = ["FILTERS", "run_demo"]

# The simulator's sensor noise is known, its sensor has no distortion and its drive acts on commands without
# delay, so the demo tells the filters so (the defaults calibrate the commands and the camera online; the
# MR.CLAM profile adds a 0.2 s command lag). The particle filter shows global localization: a uniform start.
_KNOWN = {"range_std": 0.1, "bearing_std": 0.035, "lag": 0.0, "calibrate": False}
FILTERS = {
    "EKF": ("ekf-localization", _KNOWN),
    "Particle filter": (
        "pf-localization",
        {**_KNOWN, "calibrate_range": False, "particles": 5000, "init": "uniform"},
    ),
}


def run_demo(out: Path, seed: int = 0, force: bool = False, duration: float = 180.0) -> dict:
    """Write ``out/report.html``, ``out/metrics.json`` and the EKF's ``estimate.tum`` with the truth at its
    epochs (``groundtruth.tum``, for ``locmap eval``); return the metrics."""
    with staging(out, force) as tmp:
        start = time.perf_counter()
        robot, robot_metrics, (ekf, truth) = _robot_section(seed, duration)
        (tmp / "estimate.tum").write_text(format_tum(ekf.last_per_epoch().trajectory()))
        (tmp / "groundtruth.tum").write_text(format_tum(truth))
        linear, linear_metrics = linear_section(np.random.default_rng(seed))
        umbmark, umbmark_metrics = umbmark_section(np.random.default_rng(seed))
        sonar, sonar_metrics = sonar_section(np.random.default_rng(seed))
        sections = [robot, umbmark, sonar, linear]
        metrics = {
            "seed": seed,
            "robot": robot_metrics,
            "umbmark": umbmark_metrics,
            "sonar": sonar_metrics,
            "linear": linear_metrics,
        }
        metrics["summary"] = {
            **{f"{k}_{m}": v[m] for k, v in robot_metrics.items() for m in ("ate_rmse_m", "nees_mean")},
            "linear_nees_mean": linear_metrics["linear_nees_mean"],
            "runtime_s": time.perf_counter() - start,
        }
        write_report(tmp, "locmap demo", sections)
        write_json(tmp / "metrics.json", metrics)
    return metrics


def _robot_section(seed: int, duration: float) -> tuple[Section, dict, tuple[Result, Trajectory]]:
    rec = demo_scenario(seed=seed, duration=duration)
    results, metrics, series = {}, {}, {}
    for label, (name, given) in FILTERS.items():
        result = estimate(name, rec, seed, **given)
        key = name.split("-")[0]
        results[label] = result
        scores = score_result(result, rec.groundtruth)
        metrics[key], series[label] = scores.metrics, {**scores.series, "truth": scores.truth}
    std = np.sqrt(np.diag(rec.metadata["sensors"]["landmarks"]["R"]))
    sec = Section(
        "Simulated robot: EKF and particle-filter localization",
        [
            f"A differential-drive robot drives {duration:.0f} s around a 20 m square world with "
            f"{len(rec.landmarks)} known landmarks, seeing them with a range-bearing sensor "
            f"(standard deviations {std[0]:.2f} m and {np.degrees(std[1]):.1f} degrees). Both filters "
            "start from the data (no ground truth) and are scored against the simulator's truth without "
            "alignment. The particle filter starts uniform over the map (global localization), the EKF "
            "from a first fix on three landmarks.",
        ],
        tables=[
            [["filter", "ATE RMSE [m]", "max [m]", "heading RMSE [rad]", "mean NEES", "NEES in 95%"]]
            + [
                [
                    label,
                    m["ate_rmse_m"],
                    m["ate_max_m"],
                    m["heading_rmse_rad"],
                    m["nees_mean"],
                    m["nees_within_95"],
                ]
                for label, m in zip(FILTERS, metrics.values(), strict=True)
            ]
        ],
    )
    ekf = results["EKF"]
    est = {label: r.mean for label, r in results.items()}
    truth = rec.groundtruth.planar
    fig = figures.trajectory(est, truth, ekf.cov, rec.landmarks.xy, title="Simulated run")
    sec.figures.append(("robot_trajectory", fig, "Estimates against ground truth; EKF 3-sigma ellipses"))
    s = series["EKF"]
    fig = figures.errors_with_bounds(s["t"], s["error"], s["sigma"], ["x [m]", "y [m]", "theta [rad]"])
    sec.figures.append(("robot_errors", fig, "EKF errors with its 3-sigma bounds"))
    lo, hi = chi2_interval(3, 1, 0.95)
    for label in FILTERS:
        s = series[label]
        fig = figures.consistency(s["t"], s["nees"], lo, hi, f"{label} NEES", 3)
        sec.figures.append(
            (f"robot_nees_{label.split()[0].lower()}", fig, f"{label} NEES, 95% chi-square band")
        )
    return sec, metrics, (ekf, series["EKF"]["truth"])
