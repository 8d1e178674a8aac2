"""Where the wall time of ``locmap run ekf-localization --dataset mrclam7 --robot 1 --no-report`` goes.

Each repeat runs the whole command in a fresh interpreter (as the ``locmap`` script does) with timers around
the dataset loading (``datasets.load_recording``) and the pipeline's ``run`` (the filter and its smoother).
The parent times the process from spawn to exit. Printed per phase, the median over the repeats:

- start: interpreter start, imports, argument parsing and settings checks, and exit (the rest of the wall),
- load: the dataset as a Recording,
- filter: the pipeline's run,
- write: the run folder (estimates, ground truth, metrics.json), from the filter's end to ``main``'s return,

and the real-time factor over the estimates' span (goal: at least 500x). Recordings are cached in a user
cache folder (``locmap.data.cache``): the first repeat runs with an empty cache (``cold``), the rest with it
filled (``warm``); ``--no-cache`` sets ``LOCMAP_CACHE=off`` for all of them.
``--src`` measures another checkout's ``src`` (for a before/after on one machine).
Run: ``python benchmarks/bench_run_split.py [--repeats 5] [--no-cache] [--src ../main/src]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
ARGV = ["run", "ekf-localization", "--dataset", "mrclam7", "--robot", "1", "--no-report", "--force"]

CHILD = r"""
import dataclasses, json, sys, time
marks = {}
import locmap.cli as cli
import locmap.data.datasets as datasets
import locmap.pipelines.registry as registry

def timed(name, f):
    def wrapper(*a, **k):
        t0 = time.perf_counter()
        out = f(*a, **k)
        marks[name] = time.perf_counter() - t0
        marks[name + "_end"] = time.perf_counter()
        if name == "filter":
            marks["span"] = float(out.t[-1] - out.t[0])
        return out
    return wrapper

load, get = datasets.load_recording, registry.get
datasets.load_recording = timed("load", load)
registry.get = lambda name: dataclasses.replace(get(name), run=timed("filter", get(name).run))
code = cli.main(sys.argv[1:])
marks["write"] = time.perf_counter() - marks.pop("filter_end")
marks.pop("load_end")
print(json.dumps(marks), file=sys.stderr)
sys.exit(code)
"""


def run_once(out: Path, env: dict) -> dict:
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, *ARGV, "--out", str(out)], env=env, capture_output=True, text=True
    )
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"the command failed ({proc.returncode}):\n{proc.stderr}")
    marks = json.loads(proc.stderr.strip().splitlines()[-1])
    marks["wall"] = wall
    marks["start"] = wall - marks["load"] - marks["filter"] - marks["write"]
    return marks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-cache", action="store_true", help="run with LOCMAP_CACHE=off")
    ap.add_argument("--src", type=Path, default=SRC, help="the locmap source tree to run")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPATH=str(args.src), XDG_CACHE_HOME=str(Path(tmp) / "cache"))
        env.pop("LOCMAP_CACHE", None)
        if args.no_cache:
            env["LOCMAP_CACHE"] = "off"
        runs = [run_once(Path(tmp) / "run", env) for _ in range(args.repeats)]
    groups = {"all": runs} if args.no_cache else {"cold": runs[:1], "warm": runs[1:]}
    print(f"locmap {' '.join(ARGV[:-1])} (median per group, seconds)")
    for label, group in groups.items():
        if not group:
            continue
        med = {
            k: statistics.median(r[k] for r in group) for k in ("start", "load", "filter", "write", "wall")
        }
        split = "  ".join(f"{k} {med[k]:.3f}" for k in ("start", "load", "filter", "write"))
        factor = statistics.median(r["span"] / r["wall"] for r in group)
        print(
            f"  {label:<4} (n={len(group)}): {split}  wall {med['wall']:.3f}  "
            f"estimates {group[0]['span']:.0f} s -> {factor:.0f}x real time (goal >= 500x)"
        )


if __name__ == "__main__":
    main()
