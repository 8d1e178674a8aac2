"""Evidence for EKF-SLAM and FastSLAM on full-length real data, and EKF-SLAM's inconsistency on long runs.

    python evidence/slam.py [--out runs/evidence-slam] [--skip-vp] [--only-nees] [--nees-runs 20]

Runs, each into its own folder with metrics.json, landmarks.csv and report.html:
  ekf-slam on MR.CLAM Dataset7 robot 1 (known association by barcode), the whole run;
  fastslam 1.0 and 2.0 (100 particles) on the same;
  ekf-slam and fastslam 2.0 (100 particles) on the whole of Victoria Park (unknown association, Ackermann
  model, GPS error).
Then the pose NEES of EKF-SLAM averaged over seeded simulated runs of the demo loop (600 s, many laps),
against its 95% band: the known inconsistency of the linearized filter on long nonlinear runs
(``nees_over_time.png``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from locmap.data.datasets import load_recording
from locmap.data.sim import demo_scenario
from locmap.evaluation.consistency import chi2_interval
from locmap.geometry.angles import wrap
from locmap.models.drives import DifferentialDrive
from locmap.models.sensors import RangeBearing
from locmap.pipelines import runner
from locmap.pipelines.ekf_slam import PIPELINE as EKF
from locmap.pipelines.fastslam import PIPELINE as FAST
from locmap.pipelines.odometry import walk
from locmap.slam.ekf_slam import EkfSlam

KEYS = (
    "ate_aligned_rmse_m",
    "landmark_rmse_m",
    "gnss_rmse_m",
    "gnss_fixes_scored",
    "gnss_fixes_dropped",
    "loop_closures",
    "runtime_s",
    "realtime_factor",
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/evidence-slam"))
    ap.add_argument("--skip-vp", action="store_true", help="skip the Victoria Park run")
    ap.add_argument("--nees-runs", type=int, default=20)
    ap.add_argument("--nees-duration", type=float, default=600.0, help="seconds of each simulated run")
    ap.add_argument("--only-nees", action="store_true", help="only the simulated NEES runs")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {}
    mrclam = None if args.only_nees else load_recording("mrclam7", robot=1)
    jobs = [
        ("ekf-slam_mrclam7_r1", EKF, mrclam, {}),
        ("fastslam1_mrclam7_r1", FAST, mrclam, {"version": 1}),
        ("fastslam2_mrclam7_r1", FAST, mrclam, {"version": 2}),
    ]
    if args.only_nees:
        jobs = []
    elif not args.skip_vp:
        vp = load_recording("victoria-park")
        jobs.append(("ekf-slam_victoria-park", EKF, vp, {}))
        jobs.append(("fastslam2_victoria-park", FAST, vp, {"version": 2, "particles": 100}))
    for name, pipeline, rec, settings in jobs:
        m = runner.run(pipeline, rec, settings, args.out / name, dataset=name, force=True)
        summary[name] = {k: m[k] for k in KEYS if k in m} | {"counters": m["counters"]}
        print(name, json.dumps(summary[name]))
    summary["nees_long_runs"] = nees_over_time(
        args.out / "nees_over_time.png", args.nees_runs, args.nees_duration
    )
    print("nees_long_runs", json.dumps(summary["nees_long_runs"]))
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))


def nees_over_time(path: Path, runs: int, duration: float) -> dict:
    """Average pose NEES of EKF-SLAM (known association) over ``runs`` simulated loops; figure at ``path``."""
    series = []
    for seed in range(runs):
        rec = demo_scenario(seed=seed, duration=duration)
        meta = rec.metadata
        drive = DifferentialDrive(meta["wheel_base"])
        R = np.array(meta["sensors"]["landmarks"]["R"])
        gt = rec.groundtruth
        slam = EkfSlam(gt.planar[0], np.diag([1e-6, 1e-6, 1e-8]), RangeBearing(), R)
        stream = rec["landmarks"]
        t, nees = [], []
        for step in walk(rec, "wheels", ("landmarks",)):
            if step.u is not None:
                slam.predict(drive, step.u, drive.input_noise(step.u, k_left=meta["k_left"]))
                continue
            row = stream.row(step.index)
            slam.observe_known(row["id"], np.column_stack([row["range"], row["bearing"]]))
            e = slam.pose - gt.interpolate(np.array([step.t])).planar[0]
            e[2] = wrap(e[2])
            t.append(step.t)
            nees.append(e @ np.linalg.solve(slam.pose_cov, e))
        series.append((np.array(t), np.array(nees)))
    n = min(len(s[1]) for s in series)
    t = series[0][0][:n]
    mean = np.mean([s[1][:n] for s in series], axis=0)
    lo, hi = chi2_interval(3, runs, 0.95)
    fig = Figure(figsize=(8, 4))
    ax = fig.add_subplot()
    ax.semilogy(t, mean, lw=1.0, label=f"EKF-SLAM pose NEES, mean of {runs} runs")
    ax.axhline(lo, color="k", ls="--", lw=0.8)
    ax.axhline(hi, color="k", ls="--", lw=0.8, label="95% band")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("NEES (3 dof)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=100)
    quarter = n // 4
    return {
        "runs": runs,
        "band": [lo, hi],
        "first_quarter_mean": float(mean[:quarter].mean()),
        "last_quarter_mean": float(mean[-quarter:].mean()),
        "fraction_inside": float(np.mean((mean >= lo) & (mean <= hi))),
    }


if __name__ == "__main__":
    main()
