"""SPP from RINEX, satellite positions and clocks included: ``spp_batch`` over the hour against ``spp`` per
epoch, in the same run, on GEONET 0759 (120 epochs). Each is timed ``REPEATS`` times, interleaved, keeping
the fastest. Prints ms per epoch of each, the ratio, and the largest difference of the fixes (goal: at most
1 ms per epoch, fixes within a few millimetres).

    python benchmarks/bench_gnss_spp.py      (uses LOCMAP_DATA or ../shared/data)
"""

from __future__ import annotations

import time

import numpy as np

from locmap.data.formats.rinex import read_navigation, read_observations
from locmap.data.paths import data_dir
from locmap.positioning.ephemeris import Ephemerides
from locmap.positioning.spp import spp
from locmap.positioning.spp_batch import spp_batch

REPEATS = 10


def per_epoch(obs, nav, eph):
    x, out = None, []
    for k, t in enumerate(obs.t):
        x = spp(
            t, obs.prn(), obs.obs["C1"][k], eph, ion_alpha=nav.ion_alpha, ion_beta=nav.ion_beta, x0=x
        ).fix.x
        out.append(x)
    return np.array(out)


def batched(obs, nav, eph):
    return spp_batch(obs.t, obs.prn(), obs.obs["C1"], eph, ion_alpha=nav.ion_alpha, ion_beta=nav.ion_beta).x


def main():
    base = data_dir()
    if base is None:
        raise SystemExit("shared data not found: set LOCMAP_DATA")
    obs = read_observations(base / "gnss/rinex/07590920.05o")
    nav = read_navigation(base / "gnss/rinex/07590920.05n")
    eph = Ephemerides.from_records(nav.records)
    best = {"spp per epoch": np.inf, "spp_batch": np.inf}
    fixes = {}
    for _ in range(REPEATS):
        for name, f in (("spp per epoch", per_epoch), ("spp_batch", batched)):
            start = time.perf_counter()
            fixes[name] = f(obs, nav, eph)
            best[name] = min(best[name], time.perf_counter() - start)
    n = len(obs.t)
    for name, s in best.items():
        print(f"{name:14s} {1e3 * s / n:.3f} ms/epoch")
    ratio = best["spp_batch"] / best["spp per epoch"]
    diff = np.abs(fixes["spp_batch"] - fixes["spp per epoch"]).max()
    print(f"ratio batch / per epoch {ratio:.3f}; largest fix difference {diff * 1e3:.2f} mm")


if __name__ == "__main__":
    main()
