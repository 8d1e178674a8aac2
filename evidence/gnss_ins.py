"""Evidence for the ``gnss-ins`` and ``strapdown`` pipelines on the Canadian Planetary rover, run 3: whole-run
scores through the runner (``locmap run gnss-ins --dataset planetary3``), the smoother, the receiver at 20 Hz,
the simulated 30 s and 60 s GNSS outages, and free strapdown drift.

What is fitted on what. The calibration comes from the IMU and the receiver alone (``inertial_setup``): the
IMU's clock offset (gyro yaw rate against the receiver's course rate, whole run), its up axis (gravity over
the first second), its noise (the spread while driving), its forward axis and the antenna lever arm's sign
(smallest median GNSS NIS of short filter runs over the first 60 s; the lever arm's size is the .mat's
``larm``, a number of the dataset). The reference pose only scores; the comparison runs below with the
other lever arms are labelled diagnostics, never inputs.

Run: python evidence/gnss_ins.py  (uses LOCMAP_DATA or ../shared/data; a few minutes)
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from locmap.data.datasets import load_recording
from locmap.geometry import so3
from locmap.geometry.angles import wrap
from locmap.pipelines import runner
from locmap.pipelines.registry import get

OUTAGES = ((166.0, 30.0), (166.0, 60.0))  # [s after the first reference pose, s], as the issue states them


def heading_rmse_deg(folder: Path) -> float:
    """Heading RMSE [deg] of estimate.tum against groundtruth.tum at the scored epochs."""
    from locmap.data.formats.tum import read_tum

    est, gt = read_tum(folder / "estimate.tum"), read_tum(folder / "groundtruth.tum")
    est = est[np.isin(est.t, gt.t)]
    yaw = lambda q: np.arctan2(*so3.quat_to_matrix(q)[:, [1, 0], 0].T)  # noqa: E731
    return float(np.degrees(np.sqrt(np.mean(wrap(yaw(est.quat) - yaw(gt.quat)) ** 2))))


def show(label: str, m: dict, folder: Path) -> None:
    rt = m["realtime_factor"]
    print(
        f"{label}:\n  horizontal RMSE {m['horizontal_rmse_m']:.3f} m (p95 {m['horizontal_p95_m']:.2f}), 3-D "
        f"{m['ate_rmse_m']:.3f} m, vertical mean {m['vertical_mean_m']:+.2f} m, heading RMSE "
        f"{heading_rmse_deg(folder):.2f} deg, rotation RMSE {np.degrees(m['rotation_rmse_rad']):.2f} deg\n"
        f"  GNSS NIS mean {m.get('gnss_nis_mean') or float('nan'):.2f}; {m['verdicts'].get('nis', '')}\n"
        f"  runtime {m['runtime_s']:.1f} s (calibration runs included), realtime factor {rt:.0f}"
    )
    for w in m.get("outages", []):
        print(
            f"  outage {w['duration_s']:.0f} s: horizontal error {w['start_error_m']:.2f} m at its start, "
            f"{w['end_error_m']:.2f} m at its end, worst {w['max_error_m']:.2f} m"
        )


def main():
    rec = load_recording("planetary3")
    gt, g = rec.groundtruth, rec["gnss"]
    x = np.column_stack([np.interp(gt.t, g.t, g["xyz"][:, i]) for i in range(3)])
    e = x - gt.xyz
    print(
        f"receiver alone: horizontal RMSE {np.sqrt(np.mean(np.sum(e[:, :2] ** 2, 1))):.3f} m, 3-D "
        f"{np.sqrt(np.mean(np.sum(e**2, 1))):.3f} m\n"
    )
    stated = list(rec.metadata["synthetic_lever_arm_m"])
    neg = [-v for v in stated]
    shift = gt.t[0] - rec.span[0]  # the recording starts with the first fix, the reference later
    runs = [
        ("gnss-ins, defaults (receiver at 1 Hz, filtered)", "gnss-ins", {}),
        ("gnss-ins, smoothed", "gnss-ins", {"smooth": True}),
        ("gnss-ins, receiver at 20 Hz", "gnss-ins", {"gnss_rate": 20.0}),
        ("gnss-ins, NHC off", "gnss-ins", {"nhc": False}),
        ("diagnostic: lever arm 0", "gnss-ins", {"lever_arm": [0.0, 0.0, 0.0]}),
        ("diagnostic: lever arm +larm", "gnss-ins", {"lever_arm": stated}),
        ("diagnostic: lever arm -larm", "gnss-ins", {"lever_arm": neg}),
    ]
    for a, d in OUTAGES:
        runs.append((f"gnss-ins, outage {a:.0f}-{a + d:.0f} s", "gnss-ins", {"outages": [[a + shift, d]]}))
    runs.append(("strapdown, 60 s", "strapdown", {"duration": 60.0}))
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, name, settings) in enumerate(runs):
            out = Path(tmp) / f"run{i}"
            m = runner.run(get(name), rec, settings, out, dataset="planetary3", report=False)
            if i == 0:
                print(
                    f"calibration: IMU clock offset {m['imu_clock_offset_s']:+.3f} s (correlation "
                    f"{m['imu_clock_correlation']:.3f}), mounting roll pitch yaw "
                    f"{np.round(m['mounting_rpy_deg'], 2)} deg, forward-axis NIS {m['forward_axis_nis']}, "
                    f"lever arm {m['lever_arm_m']} m (NIS over 60 s {m['lever_arm_nis']})\n"
                )
            show(label, m, out)
            if name == "strapdown":
                print(f"  final position error {m['final_position_error_m']:.1f} m")
            for w in m.get("outages", []):
                t1 = np.array([w["t1"]])
                end = gt.interpolate(t1).xyz[0, :2]
                held = np.array([np.interp(w["t0"], g.t, g["xyz"][:, k]) for k in range(2)])
                print(f"  holding the last fix: {np.hypot(*(end - held)):.2f} m at the end")


if __name__ == "__main__":
    main()
