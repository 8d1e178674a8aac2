"""Evidence for EKF-SLAM and FastSLAM on full-length real data, and EKF-SLAM's inconsistency on long runs.

    python evidence/slam.py [--out runs/evidence-slam] [--skip-vp] [--skip-mrclam] [--only-nees]
                             [--nees-runs 20] [--nees-duration 600]

Runs, each into its own folder (``robotN/`` per robot) with metrics.json, landmarks.csv and report.html;
one set of settings per dataset (the pipelines' defaults and dataset profiles):
  ekf-slam, fastslam 1.0 and fastslam 2.0 (100 particles) on every robot of MR.CLAM Dataset7 (known
  association by barcode; ATE against Vicon after SE(2) alignment, landmark error against the surveyed
  map after alignment) and of MR.CLAM Dataset1 (no robot truth: the landmark error only);
  ekf-slam and fastslam 2.0 (100 particles) on the whole of Victoria Park (unknown association, Ackermann
  model, GPS error, loop closures with their corrections: ``*/slam_sigma.png``).
Then the pose NEES of EKF-SLAM averaged over seeded simulated runs of the demo loop (600 s, many laps),
against its 95% band: the known inconsistency of the linearized filter on long nonlinear runs
(``nees_over_time.png``). Tables are printed and everything lands in ``summary.json``.

MR.CLAM Dataset1's surveyed positions of landmarks 11 and 17 are exchanged relative to what every robot
observes (each filter puts 11 where 17 is surveyed and back, 6.1 m off, the other 13 within centimetres), so
the Dataset1 table also scores the map with those two labels exchanged (``lm_11_17_exchanged_m``).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from locmap.data.datasets import load_recording
from locmap.data.sim import demo_scenario
from locmap.evaluation.align import se2_alignment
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
    "ate_rmse_m",
    "landmark_rmse_m",
    "landmarks_scored",
    "gnss_rmse_m",
    "gnss_fixes_scored",
    "gnss_fixes_dropped",
    "loop_closures",
    "loop_closure_corrections",
    "runtime_s",
    "realtime_factor",
)
PIPELINES = (("ekf-slam", EKF, {}), ("fastslam1", FAST, {"version": 1}), ("fastslam2", FAST, {"version": 2}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/evidence-slam"))
    ap.add_argument("--skip-vp", action="store_true", help="skip the Victoria Park runs")
    ap.add_argument("--skip-mrclam", action="store_true", help="skip the MR.CLAM runs")
    ap.add_argument("--nees-runs", type=int, default=20)
    ap.add_argument("--nees-duration", type=float, default=600.0, help="seconds of each simulated run")
    ap.add_argument("--only-nees", action="store_true", help="only the simulated NEES runs")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {}
    if not (args.only_nees or args.skip_mrclam):
        for ds in ("mrclam7", "mrclam1"):
            recs = load_recording(ds, robot="all")
            for label, pipeline, settings in PIPELINES:
                name = f"{label}_{ds}"
                m = runner.run(pipeline, recs, settings, args.out / name, dataset=ds, robot="all", force=True)
                summary[name] = {r: _scores(mr) for r, mr in m["robots"].items()}
                if ds == "mrclam1":
                    for r, rec in zip(m["robots"], recs, strict=True):
                        summary[name][r]["lm_11_17_exchanged_m"] = exchanged_rmse(
                            rec, args.out / name / r / "landmarks.csv", (11, 17)
                        )
            mrclam_table(summary, ds)
    if not (args.only_nees or args.skip_vp):
        vp = load_recording("victoria-park")
        for label, pipeline, settings in (
            PIPELINES[0],
            (PIPELINES[2][0], FAST, {"version": 2, "particles": 100}),
        ):
            name = f"{label}_victoria-park"
            m = runner.run(pipeline, vp, settings, args.out / name, dataset="victoria-park", force=True)
            summary[name] = _scores(m)
        vp_table(summary, args.out)
    summary["nees_long_runs"] = nees_over_time(
        args.out / "nees_over_time.png", args.nees_runs, args.nees_duration
    )
    print(f"\nEKF-SLAM pose NEES over time ({args.out / 'nees_over_time.png'}):")
    print(json.dumps(summary["nees_long_runs"]))
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))


def _scores(m: dict) -> dict:
    return {k: m[k] for k in KEYS if k in m} | {"counters": m["counters"]}


def exchanged_rmse(rec, landmarks_csv: Path, pair: tuple[int, int]) -> float:
    """Map RMSE [m] after SE(2) alignment to the surveyed map, with the labels ``pair`` exchanged."""
    rows = list(csv.DictReader(open(landmarks_csv)))
    swap = {pair[0]: pair[1], pair[1]: pair[0]}
    ids = np.array([swap.get(int(r["id"]), int(r["id"])) for r in rows])
    xy = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    idx = rec.landmarks.index(ids)
    ok = idx >= 0
    src = np.column_stack([xy[ok], np.zeros(np.count_nonzero(ok))])
    dst = np.column_stack([rec.landmarks.xy[idx[ok], :2], np.zeros(np.count_nonzero(ok))])
    R, t = se2_alignment(src, dst)
    err = np.linalg.norm(src @ R.T + t - dst, axis=1)
    return float(np.sqrt(np.mean(err**2)))


def mrclam_table(summary: dict, ds: str) -> None:
    """Print the per-robot table of one MR.CLAM dataset."""
    cols = ["ate_rmse_m", "landmark_rmse_m", "landmarks_scored", "runtime_s"]
    if ds == "mrclam1":
        cols.insert(2, "lm_11_17_exchanged_m")
    print(f"\nMR.CLAM {ds}: " + " | ".join(["pipeline", "robot"] + cols))
    for label, _, _ in PIPELINES:
        rows = summary[f"{label}_{ds}"]
        for r, sc in rows.items():
            print(" | ".join([label, r] + [_fmt(sc.get(c)) for c in cols]))
        means = []
        for c in cols:
            vals = [sc[c] for sc in rows.values() if sc.get(c) is not None]
            means.append(float(np.mean(vals)) if vals and c != "landmarks_scored" else None)
        print(" | ".join([label, "mean"] + [_fmt(v) for v in means]))


def vp_table(summary: dict, out: Path) -> None:
    """Print the Victoria Park table and each run's loop closures."""
    cols = [
        "gnss_rmse_m",
        "gnss_fixes_scored",
        "gnss_fixes_dropped",
        "loop_closures",
        "runtime_s",
        "realtime_factor",
    ]
    print("\nVictoria Park: " + " | ".join(["pipeline", *cols, "landmarks"]))
    for label in ("ekf-slam", "fastslam2"):
        sc = summary[f"{label}_victoria-park"]
        n = sc["counters"].get("landmarks_confirmed", sc["counters"]["landmarks"])
        print(" | ".join([label] + [_fmt(sc.get(c)) for c in cols] + [str(n)]))
    for label in ("ekf-slam", "fastslam2"):
        name = f"{label}_victoria-park"
        print(f"\n{label} loop closures ({out / name / 'slam_sigma.png'}):")
        print("peak t [s] | fall t [s] | sigma peak [m] | sigma after [m]")
        for c in summary[name]["loop_closure_corrections"]:
            keys = ("t_s", "fall_t_s", "sigma_peak_m", "sigma_after_m")
            print(" | ".join(_fmt(c.get(k)) for k in keys))


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, int | np.integer):
        return str(v)
    return f"{v:.3f}"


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
