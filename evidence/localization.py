"""Evidence: ekf-localization and ukf-localization on every robot of MR.CLAM Dataset7, one set of settings.

Tables (default settings for every robot): position RMSE, heading RMSE, mean NEES of the pose, the fraction of
epochs inside the 95% NEES band, the mean NIS of the accepted readings and the median NIS of all, readings
used / gated out, relocalizations, the start (first fix) after the log's start and the realtime factor (data
duration over the wall time and over the process CPU time); the RTS-smoothed EKF against the filter; the
gated EKF with 10% of the readings replaced by outliers against the clean run. Run:
``python evidence/localization.py [ekf|ukf|smooth|outliers|all]`` (default all). The measured sensor and
command errors behind the model are printed by ``evidence/localization_errors.py``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from locmap.data.datasets import load_recording
from locmap.pipelines import ekf_localization, ukf_localization
from locmap.pipelines.runner import score_result


def _run(pipeline, rec, **settings):
    wall, cpu = time.perf_counter(), time.process_time()
    res = pipeline.run(rec, pipeline.resolve(settings), np.random.default_rng(0), lambda it, **k: it)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    m = score_result(res, rec.groundtruth).metrics
    return res, m, rec.duration / wall, rec.duration / cpu


def table(which: str, recs) -> list[list[float]]:
    pipeline = {"ekf": ekf_localization, "ukf": ukf_localization}[which].PIPELINE
    print(f"\n{pipeline.name} on mrclam7, default settings")
    print(
        "robot  rmse_m  heading_rad  nees_mean  within95  nis_mean  nis_median  used  gated_out  relocalized"
        "  start_s  rt_wall  rt_cpu"
    )
    rows = []
    for rec in recs:
        res, m, rt_wall, rt_cpu = _run(pipeline, rec)
        c, x = res.counters, res.extra_metrics
        rows.append([m["ate_rmse_m"], m["heading_rmse_rad"], m["nees_mean"], m["nees_within_95"]])
        rows[-1] += [x["nis_mean"], x["nis_median"]]
        print(
            f"{rec.metadata['robot']:>5}  {m['ate_rmse_m']:.3f}   {m['heading_rmse_rad']:.3f}        "
            f"{m['nees_mean']:7.2f}    {m['nees_within_95']:.2f}   {x['nis_mean']:7.2f}   "
            f"{x['nis_median']:8.2f}  {c['used']:>5}  {c['gated_out']:>9}  {c['relocalized']:>11}  "
            f"{x['start_time'] - rec.span[0]:7.1f}  {rt_wall:>7.0f}  {rt_cpu:>6.0f}"
        )
    mean = np.mean(rows, axis=0)
    print(
        f" mean  {mean[0]:.3f}   {mean[1]:.3f}        {mean[2]:7.2f}    {mean[3]:.2f}   {mean[4]:7.2f}   "
        f"{mean[5]:8.2f}"
    )
    return rows


def smoothed(recs) -> None:
    pipeline = ekf_localization.PIPELINE
    print("\nekf-localization: RTS smoothing (smooth=true) against the filter")
    print("robot  filter_rmse_m  smoothed_rmse_m  filter_nees  smoothed_nees")
    rows = []
    for rec in recs:
        _, f, _, _ = _run(pipeline, rec)
        _, s, _, _ = _run(pipeline, rec, smooth=True)
        rows.append([f["ate_rmse_m"], s["ate_rmse_m"], f["nees_mean"], s["nees_mean"]])
        print(f"{rec.metadata['robot']:>5}  " + "  ".join(f"{v:13.3f}" for v in rows[-1]))
    print(" mean  " + "  ".join(f"{v:13.3f}" for v in np.mean(rows, axis=0)))


def outliers(recs) -> None:
    pipeline = ekf_localization.PIPELINE
    print("\nekf-localization: 10% of the readings replaced by uniform outliers (outliers=0.1), gated")
    print("robot  clean_rmse_m  outlier_rmse_m  growth  gated_out  nees")
    for rec in recs:
        _, clean, _, _ = _run(pipeline, rec)
        res, dirty, _, _ = _run(pipeline, rec, outliers=0.1)
        growth = dirty["ate_rmse_m"] / clean["ate_rmse_m"] - 1.0
        print(
            f"{rec.metadata['robot']:>5}  {clean['ate_rmse_m']:12.3f}  {dirty['ate_rmse_m']:14.3f}  "
            f"{100 * growth:+5.1f}%  {res.counters['gated_out']:>9}  {dirty['nees_mean']:5.2f}"
        )


def main(which: str = "all") -> None:
    recs = load_recording("mrclam7")
    if which in ("ekf", "all"):
        table("ekf", recs)
    if which in ("smooth", "all"):
        smoothed(recs)
    if which in ("outliers", "all"):
        outliers(recs)
    if which in ("ukf", "all"):
        table("ukf", recs)


if __name__ == "__main__":
    main(*sys.argv[1:])
