"""Evidence: cooperative-localization against the single-robot EKF on MR.CLAM Dataset7, per robot.

Runs the same as ``locmap run ekf-localization --dataset mrclam7 --robot N`` (N = 1..5) and
``locmap run cooperative-localization --dataset mrclam7 --robot all``, both with default settings (the
cooperative filter's common settings have the single-robot defaults), and once more with the joint
filter's robot readings switched off (``--set use_robots=false``: five independent filters in one state).
Prints position RMSE, heading RMSE and mean NEES against Vicon per robot and their means, and the robot
readings used / gated.
Run: ``python evidence/cooperative.py [KEY=VALUE ...]`` (settings given to the cooperative filter).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from locmap.data.datasets import load_recording
from locmap.pipelines import cooperative, ekf_localization
from locmap.pipelines.base import parse_assignment
from locmap.pipelines.runner import score_result


def _quiet(iterable, total=None, desc=""):
    return iterable


_METRICS = ("ate_rmse_m", "heading_rmse_rad", "nees_mean")


def _cells(m: dict) -> str:
    return f"{m['ate_rmse_m']:.3f} {m['heading_rmse_rad']:.3f} {m['nees_mean']:6.1f}"


def main(*assignments: str) -> None:
    given = dict(parse_assignment(a) for a in assignments)
    recs = load_recording("mrclam7")
    rows = {}
    tic = time.perf_counter()
    single = ekf_localization.PIPELINE
    rows["ekf"] = [
        score_result(
            single.run(rec, single.resolve({}), np.random.default_rng(0), _quiet), rec.groundtruth
        ).metrics
        for rec in recs
    ]
    times = {"ekf": time.perf_counter() - tic}
    counters = {}
    for key, extra in (("alone", {"use_robots": False}), ("coop", {})):
        tic = time.perf_counter()
        results = cooperative.run(recs, cooperative.PIPELINE.resolve({**given, **extra}), None, _quiet)
        times[key] = time.perf_counter() - tic
        rows[key] = [score_result(r, rec.groundtruth).metrics for r, rec in zip(results, recs, strict=True)]
        counters[key] = [r.counters for r in results]
    print(f"MR.CLAM Dataset7, {recs[0].duration:.0f} s; cooperative settings {given or 'default'}")
    print(
        "robot | ekf: rmse_m head_rad nees | joint, robot readings off | cooperative | robot rdgs used gated"
    )
    for i, rec in enumerate(recs):
        k = counters["coop"][i]
        cells = " | ".join(_cells(rows[key][i]) for key in ("ekf", "alone", "coop"))
        print(f"{rec.metadata['robot']:>5} | {cells} | {k['robot_used']:>5} {k['robot_gated_out']:>5}")
    mean = {key: {m: float(np.mean([r[m] for r in rows[key]])) for m in _METRICS} for key in rows}
    print(" mean | " + " | ".join(_cells(mean[key]) for key in ("ekf", "alone", "coop")))
    print("run time [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in times.items()))


if __name__ == "__main__":
    main(*sys.argv[1:])
