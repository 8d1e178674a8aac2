"""Start-up time of the command line, as ratios to ``python -c "import numpy"`` measured in the same run.

Each command runs in a fresh interpreter, as the ``locmap`` script runs it (``from locmap.cli import main``),
against this checkout's ``src``; the three commands are interleaved round by round so a busy machine slows
them alike, and the median of the rounds is taken. Goals (issue 12): ``locmap --version`` at most 1.5x,
``locmap run --list`` at most 3x the numpy import; ``import locmap`` is shown too.
``--src`` measures another checkout's ``src`` (a before/after on one machine).
Run: ``python benchmarks/bench_startup.py [--rounds 15] [--src ../main/src]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
SCRIPT = "import sys; from locmap.cli import main; sys.exit(main())"
COMMANDS = {
    "import numpy": ["-c", "import numpy"],
    "import locmap": ["-c", "import locmap"],
    "locmap --version": ["-c", SCRIPT, "--version"],
    "locmap run --list": ["-c", SCRIPT, "run", "--list"],
}
GOALS = {"locmap --version": 1.5, "locmap run --list": 3.0}


def wall(args: list[str], env: dict) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--src", type=Path, default=SRC, help="the locmap source tree to run")
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=str(args.src))
    for cmd in COMMANDS.values():  # warm the file cache and the .pyc files
        wall(cmd, env)
    times = {name: [] for name in COMMANDS}
    for _ in range(args.rounds):
        for name, cmd in COMMANDS.items():
            times[name].append(wall(cmd, env))
    ref = statistics.median(times["import numpy"])
    print(f"median of {args.rounds} rounds; python -c 'import numpy' = {ref * 1e3:.0f} ms")
    for name, ts in times.items():
        med = statistics.median(ts)
        goal = f"  (goal <= {GOALS[name]:g}x)" if name in GOALS else ""
        print(f"  {name:<18} {med * 1e3:7.0f} ms  {med / ref:5.2f}x{goal}")


if __name__ == "__main__":
    main()
