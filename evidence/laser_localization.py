"""Evidence: occupancy grids and laser localization on the full CARMEN corrected logs.

Each part runs a pipeline exactly as ``locmap run`` does (``runner.run`` into ``OUT/<part>``, default
settings unless given) and prints the scores of its metrics.json:

- ``grid``: ``occupancy-grid`` on intel, aces and fr079 (known poses): the map's size, its agreement and
  coverage (``evaluation.maps``: occupied cells within one cell of a scan end point, and the reverse) and
  the time;
- ``mcl``: ``laser-mcl`` on intel, the map from the first half, a global start on the second half: the ATE
  over all of it, the time until localized (within 0.5 m for 10 s), and the errors after that (RMSE,
  median, the fraction within 0.1 m and 0.25 m);
- ``kidnap``: the same with a false 3 m / 60 deg odometry jump 300 s in: the time until the estimate is
  back within 0.5 m for 10 s;
- ``match`` and ``ekf``: ``scan-to-map`` alone and as the EKF's measurement, started by laser-mcl.

The corrected poses are a SLAM estimate (the reference here, not an independent truth). Run:
``python evidence/laser_localization.py [--out DIR] [PART ...] [KEY=VALUE ...]`` (all parts by default;
KEY=VALUE settings go to every part's pipeline).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from locmap.data.datasets import load_recording
from locmap.data.formats.tum import read_tum
from locmap.evaluation.scoring import convergence
from locmap.pipelines import runner
from locmap.pipelines.base import parse_assignment
from locmap.pipelines.registry import get

PARTS = {
    "grid": ("occupancy-grid", ("intel-log", "aces-log", "fr079-log"), {}),
    "mcl": ("laser-mcl", ("intel-log",), {}),
    "kidnap": ("laser-mcl", ("intel-log",), {"kidnap": [300.0, 3.0, 0.0, 1.047]}),
    "match": ("scan-to-map", ("intel-log",), {"mode": "match"}),
    "ekf": ("scan-to-map", ("intel-log",), {"mode": "ekf"}),
}


def main(argv: list[str]) -> int:
    out = Path(tempfile.mkdtemp(prefix="laser_localization."))
    if "--out" in argv:
        i = argv.index("--out")
        out, argv = Path(argv[i + 1]), argv[:i] + argv[i + 2 :]
    given = dict(parse_assignment(a) for a in argv if "=" in a)
    for part in [a for a in argv if "=" not in a] or list(PARTS):
        name, logs, settings = PARTS[part]
        for log in logs:
            folder = out / f"{part}-{log}"
            start = time.perf_counter()
            m = runner.run(
                get(name), load_recording(log), {**settings, **given}, folder, dataset=log, force=True
            )
            print(f"{part} {name} {log}: {time.perf_counter() - start:.0f} s, {folder}")
            _print(part, m, folder, settings)
    return 0


def _print(part: str, m: dict, folder: Path, settings: dict) -> None:
    if part == "grid":
        print(
            f"  map agreement {m['map_agreement']:.3f}, coverage {m['map_coverage']:.3f} "
            f"({m['map_occupied_cells']} occupied cells, {m['map_reference_cells']} hit twice)"
        )
        return
    est, truth = read_tum(folder / "estimate.tum"), read_tum(folder / "groundtruth.tum")
    t = est.t - est.t[0]
    err = np.hypot(*(est.xyz[:, :2] - truth.xyz[:, :2]).T)
    print(
        f"  ATE {m['ate_rmse_m']:.3f} m over {m['matched']} scans ({t[-1]:.0f} s), localized after "
        f"{m['localized_after_s']} s, converged after {m['converged_after_s']} s; {m['counters']}"
    )
    after = t >= (m["localized_after_s"] or 0.0) + 10.0
    if "kidnap" in settings:
        hit = t >= settings["kidnap"][0]
        back = convergence(t[hit], err[hit])["localized_after_s"]
        print(f"  kidnapped at {settings['kidnap'][0]:.0f} s: back within 0.5 m for 10 s after {back} s")
        after &= ~hit | (t >= settings["kidnap"][0] + (back or np.inf) + 10.0)
    e = err[after]
    print(
        f"  after localization (+10 s, {e.size} scans): RMSE {np.sqrt(np.mean(e**2)):.3f} m, median "
        f"{np.median(e):.3f} m, within 0.1 m {np.mean(e < 0.1):.1%}, within 0.25 m {np.mean(e < 0.25):.1%}"
    )
    print("  " + json.dumps({k: m[k] for k in ("heading_rmse_rad", "ate_max_m") if k in m}))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
