"""Evidence: the health monitor of the localization filters on MR.CLAM Dataset7 with injected faults.

Each filter runs on each robot as ``locmap run FILTER --dataset mrclam7 --robot N --seed 1`` does (the
recording's profile, mrclam), once as it is and once with three faults, seeded: a kidnapping by 1 m and 90
degrees at 300 s, a 30 s blackout of readings from 400 s and a 5 s burst of wrong landmark identities from
600 s (``kidnap_at=300 blackout=[400,30] wrong_ids=[600,5]``, seconds after the recording's start). Prints
per run the position RMSE, the alarms and relocalizations (seconds after the start), the divergences
(error above 1 m for over 10 s) and how many were flagged within 10 s of their start, and each fault's
recovery time (until the error is below 0.2 m and stays there for 10 s) with its largest error.

Run: ``python evidence/health_monitor.py [FILTER ...] [--robots 1,2,3,4,5] [KEY=VALUE ...]``; filters
default to ekf, ukf, pf, grid (PF with 1000 particles).
"""

from __future__ import annotations

import sys
import time

from locmap.data.datasets import load_recording
from locmap.pipelines import estimate
from locmap.pipelines.base import parse_assignment
from locmap.pipelines.runner import score_result

FAULTS = {"kidnap_at": 300.0, "blackout": [400.0, 30.0], "wrong_ids": [600.0, 5.0]}
FILTERS = {
    "ekf": "ekf-localization",
    "ukf": "ukf-localization",
    "pf": "pf-localization",
    "grid": "grid-localization",
}


def _times(ts, t0) -> str:
    return ",".join(f"{t - t0:.1f}" for t in ts) or "-"


def _row(name, robot, label, rec, result) -> tuple[str, dict]:
    m, t0 = result.extra_metrics, rec.span[0]
    scored = score_result(result, rec.groundtruth).metrics
    h = scored["health"]
    faults = " ".join(
        f"{f['fault']}@{f['t0'] - t0:.0f}:"
        + ("never" if f["recovery_s"] is None else f"{f['recovery_s']:.1f}s")
        + f"/{f['max_error_m']:.2f}m"
        for f in h["faults"]
    )
    line = (
        f"{name:5s} {robot} {label:6s} ate {scored['ate_rmse_m']:.3f}"
        f"  alarms {_times(m['health_alarm_times'], t0)}"
        f"  reloc {_times(m['relocalization_times'], t0)}  diverged {h['divergences']} flagged "
        f"{h['divergences_flagged']}  {faults}"
    )
    return line, h


def main(*args: str) -> None:
    robots, filters, given = [1, 2, 3, 4, 5], [], {}
    it = iter(args)
    for a in it:
        if a == "--robots":
            robots = [int(r) for r in next(it).split(",")]
        elif "=" in a:
            given.update([parse_assignment(a)])
        else:
            filters.append(a)
    recs = load_recording("mrclam7")
    unflagged = 0
    for key in filters or list(FILTERS):
        extra = {"particles": 1000} if key == "pf" else {}
        for robot in robots:
            rec = recs[robot - 1]
            for label, faults in (("clean", {}), ("faults", FAULTS)):
                tic = time.perf_counter()
                result = estimate(FILTERS[key], rec, seed=1, **extra, **faults, **given)
                line, h = _row(key, robot, label, rec, result)
                unflagged += h["divergences"] - h["divergences_flagged"]
                print(f"{line}  ({time.perf_counter() - tic:.0f} s)", flush=True)
    print(f"divergences not flagged within 10 s: {unflagged}")


if __name__ == "__main__":
    main(*sys.argv[1:])
