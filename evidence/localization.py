"""Evidence: ekf-localization (and ukf-localization) on every robot of MR.CLAM Dataset7, one set of settings.

Prints position RMSE, heading RMSE, mean NEES, the fraction of epochs inside the 95% NEES band and the
readings used / gated out per robot, and the means. Run: ``python evidence/localization.py [ekf|ukf]``.
"""

from __future__ import annotations

import sys

import numpy as np

from locmap.data.datasets import load_recording
from locmap.pipelines import ekf_localization, ukf_localization
from locmap.pipelines.scoring import score


def main(which: str = "ekf") -> None:
    pipeline = {"ekf": ekf_localization, "ukf": ukf_localization}[which].PIPELINE
    rows = []
    print(f"{pipeline.name} on mrclam7, default settings")
    print("robot  rmse_m  heading_rad  nees_mean  within95  used  gated_out")
    for rec in load_recording("mrclam7"):
        res = pipeline.run(rec, pipeline.resolve({}), np.random.default_rng(0), lambda it, **k: it)
        m, _ = score(res, rec.groundtruth)
        c = res.counters
        rows.append([m["ate_rmse_m"], m["heading_rmse_rad"], m["nees_mean"], m["nees_within_95"]])
        print(
            f"{rec.metadata['robot']:>5}  {m['ate_rmse_m']:.3f}   {m['heading_rmse_rad']:.3f}        "
            f"{m['nees_mean']:7.1f}    {m['nees_within_95']:.2f}   {c['used']:>5}  {c['gated_out']:>5}"
        )
    mean = np.mean(rows, axis=0)
    print(f" mean  {mean[0]:.3f}   {mean[1]:.3f}        {mean[2]:7.1f}    {mean[3]:.2f}")


if __name__ == "__main__":
    main(*sys.argv[1:])
