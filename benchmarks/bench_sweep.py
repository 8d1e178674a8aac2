"""Parallel speed of ``locmap sweep``: the same 20-run sweep on a LocalCluster of 1 worker and of 2 workers.

The sweep is the issue's: ekf-localization on MR.CLAM Dataset7, robots 1-5, seeds 0-1, ``gate`` in [0.99,
0.999], full length (``--duration 60`` for the 60 s excerpts of its CI test, started at the true pose, where
the cluster's start dominates), each worker a process with one thread. Each timing is the whole
``sweep.sweep`` call: cluster start, every run into its own folder, the table and the figure. Both sweeps
write into fresh folders, so neither resumes the other's runs; the parsed recordings come from the user cache
after a first warm-up load. Goal (issue 19): 2 workers take at most 0.65x the time of 1 on a 2-core machine.
Run: ``python benchmarks/bench_sweep.py [--duration 60]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from locmap.data.datasets import load_recording
from locmap.pipelines import sweep
from locmap.pipelines.registry import get


def timed_sweep(workers: int, out: Path, duration: float | None) -> tuple[float, list[dict]]:
    pipeline = get("ekf-localization")
    robots = {"mrclam7": [str(r) for r in range(1, 6)]}
    fixed = {} if duration is None else {"init": "truth"}  # an excerpt need not hold a first fix
    tasks = sweep.plan(pipeline, ["mrclam7"], robots, [0, 1], {"gate": [0.99, 0.999]}, fixed)
    job = sweep.Job(pipeline.name, fixed, str(out), duration=duration)
    start = time.perf_counter()
    rows = sweep.sweep(job, tasks, workers=workers)
    return time.perf_counter() - start, rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, help="excerpt length [s] (default: the whole runs)")
    args = parser.parse_args()
    load_recording("mrclam7", robot="all", cache=True)  # fill the cache of parsed recordings once
    with tempfile.TemporaryDirectory() as tmp:
        one, rows_one = timed_sweep(1, Path(tmp) / "one", args.duration)
        two, rows_two = timed_sweep(2, Path(tmp) / "two", args.duration)
    failed = [r for r in rows_one + rows_two if r["status"] != "ok"]
    if failed:
        raise SystemExit(f"{len(failed)} runs failed, e.g. {failed[0].get('error')}")
    same = [r["ate_rmse_m"] for r in rows_one] == [r["ate_rmse_m"] for r in rows_two]
    print(f"20 runs: 1 worker {one:.1f} s, 2 workers {two:.1f} s, ratio {two / one:.2f} (goal <= 0.65)")
    print(f"identical ATE in both sweeps: {same}")


if __name__ == "__main__":
    main()
