"""Human labels for the numbers of metrics.json: what each is, its unit and, where one exists, the band a
consistent estimator falls in."""

from __future__ import annotations

import math

__all__ = ["LABELS", "metric_rows"]

# key -> (label, unit, what a good or consistent value is; "" when nothing general can be said)
LABELS: dict[str, tuple[str, str, str]] = {
    "ate_rmse_m": ("Position error, RMSE (ATE)", "m", "lower is better"),
    "ate_max_m": ("Position error, largest", "m", ""),
    "heading_rmse_rad": ("Heading error, RMSE", "rad", ""),
    "rotation_rmse_rad": ("Rotation error, RMSE", "rad", ""),
    "horizontal_rmse_m": ("Horizontal error, RMSE", "m", ""),
    "horizontal_p95_m": ("Horizontal error, 95th percentile", "m", ""),
    "vertical_rmse_m": ("Vertical error, RMSE", "m", ""),
    "vertical_mean_m": ("Vertical error, mean (bias)", "m", "0"),
    "coverage": ("Share of the truth's time span with estimates", "", "1"),
    "matched": ("Estimates scored against the truth", "", ""),
    "nees_mean": ("Mean NEES (normalized estimation error squared)", "", "inside its 95% band"),
    "nees_within_95": ("Epochs whose NEES is inside the per-epoch 95% band", "", "0.95"),
    "three_sigma_coverage": ("Epochs whose errors are all inside 3 sigma", "", "0.997"),
    "landmark_rmse_m": ("Landmark map error after its SE(2) fit, RMSE", "m", ""),
    "landmarks_scored": ("Landmarks scored against the survey", "", ""),
    "gnss_rmse_m": ("Error against the GPS fixes after an SE(2) fit, RMSE", "m", ""),
    "gnss_fixes_scored": ("GPS fixes scored", "", ""),
    "gnss_fixes_dropped": ("GPS fixes dropped as outliers", "", ""),
    "final_position_error_m": ("Position error at the end (drift)", "m", ""),
    "error_per_100m": ("Final error per 100 m travelled", "m", ""),
    "reference_path_length_m": ("Reference path length", "m", ""),
    "converged_after_s": ("Time until the error stays within 0.5 m to the end", "s", ""),
    "localized_after_s": ("Time until the error first stays within 0.5 m for 10 s", "s", ""),
    "steps": ("Estimates", "", ""),
    "runtime_s": ("Run time", "s", ""),
    "realtime_factor": (
        "Real-time factor (estimates' span over run time)",
        "",
        "above 1: faster than real time",
    ),
    "nis_mean": ("Mean NIS of the accepted readings", "", ""),
    "nis_median": ("Median NIS of all readings", "", ""),
    "path_length_m": ("Estimated path length", "m", ""),
}


def metric_rows(metrics: dict) -> list[list[object]]:
    """Table rows (header first) of the scalar numbers in ``metrics``: label, value, unit, target; keys
    without a label are shown with their own name made readable."""
    rows = [["quantity", "value", "unit", "target or band"]]
    for key, value in metrics.items():
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            continue
        label, unit, target = LABELS.get(key, (_readable(key), _unit(key), ""))
        if key == "nees_mean" and "nees_band_95" in metrics:
            lo, hi = metrics["nees_band_95"]
            target = f"[{lo:.3g}, {hi:.3g}] (95%)"
        rows.append([label, value, unit, target])
    return rows


def _unit(key: str) -> str:
    for suffix, unit in (("_m", "m"), ("_rad", "rad"), ("_s", "s"), ("_deg", "deg")):
        if key.endswith(suffix):
            return unit
    return ""


def _readable(key: str) -> str:
    unit = _unit(key)
    stem = key[: -len(unit) - 1] if unit else key
    return stem.replace("_", " ").capitalize()
